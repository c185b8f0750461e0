"""Throughput of navgame against its peers, measured in the same run on the same machine.

(a) PettingZoo parallel env, one world: navgame's ``parallel_env("fig4", nominal=True)`` (the obstacles as agents, the
    robot on the navigation function; the paper's start, jittered) and ``parallel_env("fig4")`` (its default
    starts, sampled from the benchmark's start distribution at every reset) against mpe2's
    ``simple_tag_v3.parallel_env(continuous_actions=True)``.
    Both get pre-drawn random actions from their own action spaces (so the sampler is not timed) and are
    reset when their episode ends (resets are timed). Unit: env steps per second.
(b) Batched simulator: :class:`navgame.sim.batch.BatchSim` stepped with a scripted adversary (``static``: zero
    velocities; ``swarm``: the Figs. 4-5 swarm law) at B = 1, 64, 1024, 8192 worlds, finished worlds restarted
    in place, against VMAS (``simple_tag`` and ``navigation``, ``device="cpu"``, continuous actions, random
    actions) at the same B. Unit: world steps per second (B x steps / s).

Every contender is timed in interleaved rounds (``--repeats``) with each thread count of ``--threads``
(numba's and torch's alike, default 1 and 2) and its best figure is reported with the thread count that gave
it: the machine is shared, and torch with 2 threads on 2 busy cores runs several times slower than with 1.

Goals: PettingZoo env >= 20x mpe2 (with its default, sampled starts: the learning-layer issue's target);
batch >= 10x VMAS (each navgame row against the faster of the two VMAS scenarios at the same B; the table also
gives every pairwise ratio). ``--profile`` adds a short cProfile of
navgame's env step.

Install the peers with ``pip install -c constraints.txt -e ".[bench]"`` (mpe2 1.1.1, the last release with
``simple_tag_v3``; vmas 1.5.2, which accepts torch 2.13.0 and pulls gym 0.26.2 and pyglet 1.5.27). A missing
peer is an error (one line, exit status 1), not a skipped comparison: ``--skip-pettingzoo`` /
``--skip-batch`` leave a section out on purpose. ``--check-peers`` only imports the peers and builds one env
of each (a smoke test).

Usage::

    nice -n 10 python benchmarks/env_throughput.py            # about 2 minutes on 2 cores (--profile: +1)
    python benchmarks/env_throughput.py --seconds 0.5 --batch-sizes 1 64   # a quick look
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from navgame.game.scenarios import make
from navgame.policies import make_adversary

Row = tuple[str, str, float]


def _timed(step: Callable[[], int], seconds: float, min_calls: int = 3) -> tuple[float, int]:
    """Call ``step`` (which returns how many units it did) for at least ``seconds``; units per second."""
    units = 0
    calls = 0
    t0 = time.perf_counter()
    while True:
        units += step()
        calls += 1
        el = time.perf_counter() - t0
        if el >= seconds and calls >= min_calls:
            return units / el, calls


def _action_pool(env: Any, agents: Sequence[str], size: int, seed: int) -> dict[str, np.ndarray]:
    """``size`` random actions per agent from its own action space."""
    pool = {}
    for i, a in enumerate(agents):
        sp = env.action_space(a)
        sp.seed(seed + i)
        pool[a] = np.stack([sp.sample() for _ in range(size)])
    return pool


def pz_loop(env: Any, seed: int = 0, pool_size: int = 512) -> Callable[[], int]:
    """A step function for a PettingZoo parallel env with random actions, resetting at episode end."""
    env.reset(seed=seed)
    agents = list(env.possible_agents)
    pool = _action_pool(env, agents, pool_size, seed)
    state = {"i": 0, "ep": seed}

    def step() -> int:
        i = state["i"] % pool_size
        state["i"] += 1
        env.step({a: pool[a][i] for a in env.agents})
        if not env.agents:
            state["ep"] += 1
            env.reset(seed=state["ep"])
        return 1

    return step


def set_threads(n: int) -> None:
    """Use ``n`` threads in numba's parallel kernels and in torch (both capped at what they allow)."""
    import numba

    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    try:
        import torch

        torch.set_num_threads(n)
    except ImportError:
        pass


def best_of(
    loops: Sequence[tuple[str, Callable[[], int]]], seconds: float, repeats: int, threads: Sequence[int]
) -> list[tuple[float, int]]:
    """Best rate of each loop and the thread count that gave it, over ``repeats`` interleaved rounds.

    Every contender runs with each thread count of ``threads`` (numba and torch alike) in every round; on a
    shared machine the best of interleaved rounds is the least disturbed figure for all of them (torch with
    2 threads on 2 busy cores can be 5-10x slower than with 1).
    """
    best = [(0.0, 0)] * len(loops)
    for _ in range(repeats):
        for t in threads:
            set_threads(t)
            for i, (_name, fn) in enumerate(loops):
                rate, _ = _timed(fn, seconds)
                if rate > best[i][0]:
                    best[i] = (rate, t)
    set_threads(max(threads))
    return best


INSTALL_PEERS = "pip install -c constraints.txt -e '.[bench]'"


def require_mpe2_simple_tag() -> Any:
    """mpe2's ``simple_tag_v3`` module, or exit with a one-line error (mpe2 >= 1.2 ships only v4)."""
    try:
        from mpe2 import simple_tag_v3
    except ImportError as exc:
        try:
            from importlib.metadata import version

            have = f"mpe2 {version('mpe2')} is installed"
        except Exception:  # noqa: BLE001 - PackageNotFoundError and friends
            have = "mpe2 is not installed"
        raise SystemExit(
            f"error: the PettingZoo peer needs mpe2's simple_tag_v3 (mpe2 1.1.1; 1.2 renamed it simple_tag_v4) "
            f"but {have} ({exc}); run {INSTALL_PEERS}, or pass --skip-pettingzoo"
        ) from None
    return simple_tag_v3


def require_vmas() -> Any:
    """The ``vmas`` module, or exit with a one-line error."""
    try:
        import vmas
    except ImportError as exc:
        raise SystemExit(
            f"error: the batch peer needs vmas ({exc}); run {INSTALL_PEERS}, or pass --skip-batch"
        ) from None
    return vmas


def check_peers(pettingzoo: bool = True, batch: bool = True) -> None:
    """Import the peers and build (and step) one env of each."""
    if pettingzoo:
        pz_loop(require_mpe2_simple_tag().parallel_env(continuous_actions=True))()
        print("mpe2 simple_tag_v3: ok")
    if batch:
        require_vmas()
        vmas_loop(2, "simple_tag")()
        print("vmas simple_tag: ok")


def bench_pettingzoo(seconds: float, repeats: int = 2, threads: Sequence[int] = (1, 2)) -> list[Row]:
    """(a): env steps per second of navgame's and mpe2's parallel envs."""
    from navgame.envs.pettingzoo import parallel_env

    simple_tag_v3 = require_mpe2_simple_tag()
    loops = [
        ("navgame fig4 parallel_env", pz_loop(parallel_env("fig4", nominal=True))),
        ("navgame fig4 parallel_env sampled", pz_loop(parallel_env("fig4"))),
        ("mpe2 simple_tag_v3 parallel_env", pz_loop(simple_tag_v3.parallel_env(continuous_actions=True))),
    ]
    for _, fn in loops:  # warm-up (numba's cache, first resets)
        for _ in range(200):
            fn()
    rates = best_of(loops, seconds, repeats, threads)
    return [("pettingzoo B=1", f"{name} [{t}t]", rate) for (name, _), (rate, t) in zip(loops, rates)]


def navgame_batch_loop(B: int, adversary: str, scenario: str = "fig4") -> Callable[[], int]:
    """A step function for ``B`` worlds of ``scenario`` with ``adversary``, finished worlds restarted."""
    sc = make(
        scenario, nominal=True
    )  # the paper's start: a fixed workload (the benchmark samples varied ones)
    sim = sc.make_sim()
    adv = make_adversary(adversary)
    seeds = np.arange(B, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv.reset(sim)
    state = {"next": B}

    def step() -> int:
        s = sim.step(adv.act(sim))
        done = np.flatnonzero(s.outcome != 0)
        if done.size:
            new = np.arange(state["next"], state["next"] + done.size, dtype=np.int64)
            state["next"] += done.size
            sim.reset_worlds(done, new, *sc.sample_start(new))
        return B

    return step


def vmas_loop(B: int, scenario: str) -> Callable[[], int]:
    """A step function for VMAS ``scenario`` with ``B`` envs on the CPU and random actions."""
    import torch
    import vmas

    env = vmas.make_env(scenario, num_envs=B, device="cpu", continuous_actions=True, seed=0)
    env.reset()
    gen = torch.Generator().manual_seed(0)
    lows = [torch.as_tensor(env.action_space[i].low) for i in range(env.n_agents)]
    highs = [torch.as_tensor(env.action_space[i].high) for i in range(env.n_agents)]

    def step() -> int:
        acts = [lo + (hi - lo) * torch.rand((B, lo.shape[0]), generator=gen) for lo, hi in zip(lows, highs)]
        env.step(acts)
        return B

    return step


def bench_batch(
    batch_sizes: Sequence[int], seconds: float, repeats: int = 2, threads: Sequence[int] = (1, 2)
) -> list[Row]:
    """(b): world steps per second of BatchSim (static, swarm) and VMAS (simple_tag, navigation)."""
    rows: list[Row] = []
    require_vmas()
    for B in batch_sizes:
        loops = [
            (f"navgame BatchSim fig4 {adv.split(':')[0]}", navgame_batch_loop(B, adv))
            for adv in ("static", "swarm:nu1=3,nu2=5")
        ]
        loops += [(f"vmas {scen} cpu", vmas_loop(B, scen)) for scen in ("simple_tag", "navigation")]
        for _, fn in loops:
            fn()
        rates = best_of(loops, seconds, repeats, threads)
        for (name, _), (rate, t) in zip(loops, rates):
            rows.append((f"batch B={B}", f"{name} [{t}t]", rate))
            print(f"  {rows[-1][1]:<40} B={B:<5d} {rate:>12,.0f} world-steps/s", flush=True)
    return rows


def print_table(rows: Sequence[Row], file: Any = sys.stdout) -> None:
    """Rows grouped by section, each navgame row with its ratio to each peer of the section."""
    print(
        f"\n{'section':<16} {'what (best thread count)':<44} {'steps/s':>12}  ratios (navgame / peer)",
        file=file,
    )
    for section in dict.fromkeys(r[0] for r in rows):
        sec = [r for r in rows if r[0] == section]
        peers = [r for r in sec if not r[1].startswith("navgame")]
        for _, what, rate in sec:
            ratios = ""
            if what.startswith("navgame"):
                ratios = "  ".join(f"{rate / p[2]:6.1f}x {p[1].split()[1]}" for p in peers)
            print(f"{section:<16} {what:<44} {rate:>12,.0f}  {ratios}", file=file)


def check_goals(rows: Sequence[Row]) -> list[str]:
    """Goal lines: PettingZoo >= 20x mpe2, batch >= 10x VMAS (each navgame row against the faster VMAS)."""
    out = []
    pz = [r for r in rows if r[0].startswith("pettingzoo")]
    peer = [r[2] for r in pz if r[1].startswith("mpe2")]
    for _, what, rate in pz:
        if peer and what.startswith("navgame"):
            q = rate / peer[0]
            out.append(f"pettingzoo {what}: {q:.1f}x mpe2 (goal 20x): {'met' if q >= 20 else 'NOT met'}")
    for section in dict.fromkeys(r[0] for r in rows if r[0].startswith("batch")):
        sec = [r for r in rows if r[0] == section]
        peers = [r[2] for r in sec if r[1].startswith("vmas")]
        if not peers:
            continue
        for _, what, rate in sec:
            if what.startswith("navgame"):
                q = rate / max(peers)
                out.append(f"{section} {what}: {q:.1f}x the faster VMAS (goal 10x): "
                           f"{'met' if q >= 10 else 'NOT met'}")  # fmt: skip
    return out


def profile_env_step(steps: int = 3000, top: int = 18) -> str:
    """cProfile of navgame's parallel env stepping with random actions; the ``top`` lines by own time."""
    from navgame.envs.pettingzoo import parallel_env

    fn = pz_loop(parallel_env("fig4", nominal=True))
    for _ in range(100):
        fn()
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(steps):
        fn()
    pr.disable()
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()


def profile_batch(B: int, adversary: str, seconds: float = 2.0) -> str:
    """Where a BatchSim step loop spends its time at ``B`` worlds: shares of wall time by part."""
    fn = navgame_batch_loop(B, adversary)
    fn()
    pr = cProfile.Profile()
    t0 = time.perf_counter()
    n = 0
    pr.enable()
    while time.perf_counter() - t0 < seconds:
        fn()
        n += 1
    pr.disable()
    el = time.perf_counter() - t0
    parts = {"kernel": 0.0, "adversary.act": 0.0, "sample_start": 0.0, "reset_worlds": 0.0, "clip": 0.0}
    for (_f, _l, name), (_cc, _nc, tt, ct, _callers) in pstats.Stats(pr).stats.items():  # type: ignore[attr-defined]
        if name in ("_step_parallel", "_step_serial"):
            parts["kernel"] += tt
        elif name == "act":
            parts["adversary.act"] += ct
        elif name in ("sample_start", "reset_worlds"):
            parts[name] += ct
        elif name in ("clip_obstacle_velocity", "_clip_rows"):
            parts["clip"] += ct
    shares = ", ".join(f"{k} {v / el:.0%}" for k, v in parts.items())
    return f"B={B} {adversary.split(':')[0]}: {n * B / el:,.0f} world-steps/s under cProfile; {shares}"


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved rounds; the best is reported")
    ap.add_argument(
        "--threads", type=int, nargs="+", default=[1, 2], help="thread counts tried for numba and torch alike"
    )
    ap.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024, 8192])
    ap.add_argument(
        "--profile",
        action="store_true",
        help="also cProfile navgame's env step and BatchSim at B = 1024, 8192",
    )
    ap.add_argument("--skip-pettingzoo", action="store_true")
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument(
        "--check-peers", action="store_true", help="only import the peers and build one env of each"
    )
    args = ap.parse_args(argv)
    # fail before any measurement, not minutes into the run
    if not args.skip_pettingzoo:
        require_mpe2_simple_tag()
    if not args.skip_batch:
        require_vmas()
    if args.check_peers:
        check_peers(not args.skip_pettingzoo, not args.skip_batch)
        return 0
    try:
        import torch

        torch_info = f"torch {torch.__version__}, {torch.get_num_threads()} threads"
    except ImportError:
        torch_info = "no torch"
    import numba

    print(f"numba {numba.__version__}, {numba.get_num_threads()} threads; {torch_info}")
    t0 = time.perf_counter()
    rows: list[Row] = []
    if not args.skip_pettingzoo:
        rows += bench_pettingzoo(args.seconds, args.repeats, args.threads)
    if not args.skip_batch:
        rows += bench_batch(args.batch_sizes, args.seconds, args.repeats, args.threads)
    print_table(rows)
    print()
    for line in check_goals(rows):
        print(line)
    if args.profile:
        print("\ncProfile of navgame parallel_env('fig4').step (random actions), by own time:")
        print(profile_env_step())
        print("BatchSim step loop (fig4, finished worlds restarted), shares of wall time:")
        for B in (1024, 8192):
            for adv in ("static", "swarm:nu1=3,nu2=5"):
                print("  " + profile_batch(B, adv), flush=True)
    print(f"total {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
