"""PPO training throughput of navgame's trainers, end to end, against SB3 + SuperSuit on the same game, in one run.

Every contender is the same Stable-Baselines3 PPO (the trainer's :func:`training.ppo.open_model`: the
config's network, activation, ``n_steps``, ``batch_size``, ``n_epochs``, fused Adam) on one CPU thread
(``OMP_NUM_THREADS=1``), run through :func:`training.ppo.learn` (checkpoints, outcome logging: everything a
training run does but the warm start and the evaluations). Only the environment differs:

``--side adversary`` (agent-steps/s: one obstacle of one world for one step)

* **train-adversary**: the adversary trainer at its defaults (:class:`training.adversary_config.TrainConfig`:
  :class:`~navgame.envs.vec.ObstacleVecEnv` on ``swarm4``, 64 worlds x 4 obstacles, one [64, 64] ReLU trunk
  that the policy and the value share, 4 epochs of minibatches of 4,096).
* **--n-epochs 5**: the defaults until 2026-12-25 (five epochs).
* **--no-shared-trunk --n-epochs 5**: that with one MLP each for the policy and the value (SB3's layout; the
  defaults before the shared trunk).
* **train-adversary, previous defaults**: the defaults this trainer had before that (tanh, 16 worlds,
  minibatches of 1,024, separate networks): the change of defaults in one number.
* **--no-shared-trunk --net-arch 32,32 --n-epochs 5** and **--no-shared-trunk --n-epochs 4 --batch-size
  8192**: cheaper updates of the separate networks, which learn slower per step (``docs/performance.md`` has
  the curves).
* **train-adversary --path supersuit**: the same config on navgame's PettingZoo env through SuperSuit
  (``ss.pettingzoo_env_to_vec_env_v1`` + ``ss.concat_vec_envs_v1``), the conventional recipe.
* **mpe2 simple_tag_v3 + SuperSuit**: the same PPO on mpe2's predator-prey game (continuous actions, 3 chasers
  + 1 prey = 4 agents, observations padded), as many agent slots. It needs mpe2 1.1.1 (the last release with
  ``simple_tag_v3``; the ``bench`` extra): without it the script stops with a one-line error and exit status 1
  rather than compare against something else.

``--side robot`` (robot-steps/s: one robot for one step)

* **train-robot**: the robot trainer at its defaults (:class:`baselines.robot_config.RobotTrainConfig`: a
  shared [64, 64] ReLU trunk, 4 epochs).
* **--n-epochs 5 --no-shared-trunk**: its defaults until 2026-12-25 (separate networks, five epochs).
* **train-robot, robot_geo.toml / robot_geo_fast.toml**: the shipped robot's config (a [256, 256] tanh
  network over the geometry layer, ten adversaries with the cage) and its fast variant ([64, 64] ReLU, the rest
  the same; the curves are in ``docs/performance.md``).
* **SuperSuit**: the defaults' PPO on the same game through navgame's PettingZoo env with the robot as its one
  agent (``robot_agent=True``, the same adversary mix), SuperSuit and the same progress shaping.

Measured: steps per second in ``collect_rollouts`` (a callback times ``_on_rollout_start`` to
``_on_rollout_end``) and overall (rollout + PPO update), the first iteration (warm-up) dropped, in process CPU
time (everything runs on one thread, so this is what a run costs whatever else the machine does) and in
wall-clock time. This machine's speed drifts by up to 2x over minutes (a shared virtual machine), so the
contenders run ``--repeats`` times in turn and the table shows each one's median: compare the ratios, which
the drift leaves alone. Takes a few minutes::

    OMP_NUM_THREADS=1 python benchmarks/train_throughput.py [--side robot] [--iters 4] [--repeats 3]

``--activations`` only times a forward and backward pass of a (1024, 64) activation, tanh against ReLU (why
the trainers default to ReLU: torch's CPU tanh is not vectorised in this build).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _timing_callback(clock: Callable[[], float]) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Timing(BaseCallback):
        """Times of each rollout (collect_rollouts) and of each whole iteration."""

        def __init__(self) -> None:
            super().__init__()
            self.rollout: list[float] = []
            self.starts: list[float] = []
            self.t_end = 0.0

        def _on_rollout_start(self) -> None:
            self.starts.append(clock())

        def _on_rollout_end(self) -> None:
            self.rollout.append(clock() - self.starts[-1])

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.t_end = clock()

    return Timing()


# ------------------------------------------------------------------------------------------ contenders
# Each returns (config, VecEnv, seed_env): the trainer's config (its PPO settings) and the env PPO trains on.


def adversary_config(**changes: Any) -> Any:
    from training.adversary_config import TrainConfig

    return TrainConfig(**changes)


def train_adversary(**changes: Any) -> Callable[[], tuple[Any, Any, bool]]:
    def make() -> tuple[Any, Any, bool]:
        from training.adversary import make_env

        cfg = adversary_config(**changes)
        return cfg, make_env(cfg), cfg.path == "native"

    return make


def mpe2_simple_tag() -> tuple[Any, Any, bool]:
    """mpe2 simple_tag_v3 through SuperSuit, as many agent slots as the adversary trainer's defaults."""
    import supersuit as ss
    from mpe2 import simple_tag_v3
    from stable_baselines3.common.vec_env import VecMonitor

    from navgame.envs.concat import supersuit_vec_env

    cfg = adversary_config()
    pe = simple_tag_v3.parallel_env(continuous_actions=True, max_cycles=25)
    pe = ss.pad_observations_v0(pe)
    return cfg, VecMonitor(supersuit_vec_env(pe, n_copies=cfg.n_worlds, seed=cfg.seed)), False


def robot_config(config: str | None = None, **changes: Any) -> Any:
    from baselines.robot_config import RobotTrainConfig

    if config is None:
        return RobotTrainConfig(**changes)
    return RobotTrainConfig.from_toml(ROOT / config).replace(**changes)


def train_robot(config: str | None = None, **changes: Any) -> Callable[[], tuple[Any, Any, bool]]:
    def make() -> tuple[Any, Any, bool]:
        from baselines.robot_env import make_env

        cfg = robot_config(config, **changes)
        return cfg, make_env(cfg), True

    return make


def robot_supersuit() -> tuple[Any, Any, bool]:
    """The robot trainer's defaults on navgame's PettingZoo env (the robot its one agent) through SuperSuit."""
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.robot_config import resolve_adversary
    from baselines.robot_env import MixedAdversary, progress_shaping
    from navgame.envs import pettingzoo as pz
    from navgame.envs.concat import supersuit_vec_env

    cfg = robot_config()
    mix = MixedAdversary([resolve_adversary(a, cfg.scenario) for a in cfg.adversary_list()])
    pe = pz.parallel_env(cfg.scenario, robot_agent=True, adversary=mix, speed_ratio=cfg.speed_ratio)
    venv: Any = VecMonitor(supersuit_vec_env(pe, n_copies=cfg.n_worlds, seed=cfg.seed))
    if cfg.progress_shaping:
        venv = progress_shaping(venv, cfg.observed()[1], cfg.progress_shaping)
    return cfg, venv, False


ADVERSARY = [
    ("train-adversary (defaults)", train_adversary()),
    ("train-adversary --n-epochs 5 (defaults before 2026-12-25)", train_adversary(n_epochs=5)),
    ("train-adversary --no-shared-trunk --n-epochs 5", train_adversary(shared_trunk=False, n_epochs=5)),
    (
        "train-adversary, previous defaults",
        train_adversary(activation="tanh", n_worlds=16, batch_size=1024, shared_trunk=False, n_epochs=5),
    ),
    # cheaper updates of separate networks, measured and rejected: they learn slower per step
    # (docs/performance.md's curves)
    (
        "train-adversary --no-shared-trunk --net-arch 32,32 --n-epochs 5",
        train_adversary(net_arch=[32, 32], shared_trunk=False, n_epochs=5),
    ),
    (
        "train-adversary --no-shared-trunk --n-epochs 4 --batch-size 8192",
        train_adversary(n_epochs=4, batch_size=8192, shared_trunk=False),
    ),
    ("train-adversary --path supersuit", train_adversary(path="supersuit")),
    ("mpe2 simple_tag_v3 + SuperSuit", mpe2_simple_tag),
]
ROBOT = [
    ("train-robot (defaults)", train_robot()),
    (
        "train-robot --n-epochs 5 --no-shared-trunk (before 2026-12-25)",
        train_robot(n_epochs=5, shared_trunk=False),
    ),
    ("train-robot robot_geo.toml (shipped)", train_robot("baselines/configs/robot_geo.toml")),
    ("train-robot robot_geo_fast.toml", train_robot("baselines/configs/robot_geo_fast.toml")),
    ("train-robot defaults, SuperSuit", robot_supersuit),
]


# ----------------------------------------------------------------------------------------- measuring


def activations(reps: int = 500) -> None:
    """Forward + backward of a (1024, 64) activation, microseconds per pass, best of 3 rounds."""
    import torch

    torch.set_num_threads(1)
    x = torch.randn(1024, 64, requires_grad=True)
    g = torch.randn(1024, 64)
    times = {}
    for name, f in (("tanh", torch.tanh), ("relu", torch.relu), ("sigmoid", torch.sigmoid)):
        best = float("inf")
        for _ in range(3):
            t = time.perf_counter()
            for _ in range(reps):
                f(x).backward(g)
            best = min(best, (time.perf_counter() - t) / reps * 1e6)
        times[name] = best
        print(f"{name:8s} {best:7.1f} us per forward + backward of (1024, 64)")
    print(f"tanh / relu: {times['tanh'] / times['relu']:.1f}x")


def measure(make: Callable[[], tuple[Any, Any, bool]], iters: int) -> dict[str, float]:
    """Train for ``iters + 1`` rollouts through the trainer's core; steps/s in rollouts and overall (CPU and
    wall-clock), the first iteration dropped."""
    from training import ppo

    cfg, env, seed_env = make()
    rollout = cfg.n_steps * env.num_envs
    cfg = cfg.replace(timesteps=rollout * (iters + 1), checkpoint_every=10**12)
    cpu, wall = _timing_callback(time.process_time), _timing_callback(time.perf_counter)
    with tempfile.TemporaryDirectory() as tmp:
        model = ppo.open_model(cfg, env, Path(tmp), None, seed_env=seed_env)
        ppo.learn(model, cfg, Path(tmp), [cpu, wall])
    env.close()
    out: dict[str, float] = {"slots": env.num_envs}
    for tag, cb in (("", cpu), ("wall_", wall)):
        r = np.asarray(cb.rollout[1:])
        it = np.diff(np.asarray(cb.starts[1:] + [cb.t_end]))
        out[f"{tag}rollout"] = rollout * len(r) / r.sum()
        out[f"{tag}overall"] = rollout * len(it) / it.sum()
        out[f"{tag}update_fraction"] = 1.0 - r.sum() / it.sum()
    return out


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # before torch is imported (below): a user setting wins
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--side", choices=["adversary", "robot"], default="adversary", help="which trainer")
    ap.add_argument("--iters", type=int, default=4, help="measured PPO iterations (after one warm-up)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds over the contenders (the median is shown)")
    ap.add_argument("--check-peers", action="store_true", help="only build the peers' vec envs, then exit")
    ap.add_argument("--activations", action="store_true", help="only time tanh against ReLU, then exit")
    args = ap.parse_args(argv)
    if args.activations:
        activations()
        return 0
    sys.path.insert(0, str(ROOT))  # training/ and baselines/ from this checkout

    try:
        import supersuit  # noqa: F401

        if args.side == "adversary":
            from mpe2 import simple_tag_v3  # noqa: F401
    except ImportError as exc:
        raise SystemExit(
            f"error: the peer needs supersuit and mpe2's simple_tag_v3 (mpe2 1.1.1; 1.2 renamed it "
            f"simple_tag_v4): {exc}; run pip install -c constraints.txt -e '.[bench]'"
        ) from None
    rows = ADVERSARY if args.side == "adversary" else ROBOT
    if args.check_peers:
        for name, make in rows:
            if "SuperSuit" in name or "supersuit" in name:
                make()[1].close()
                print(f"{name}: ok")
        return 0
    unit = "agent" if args.side == "adversary" else "robot"
    print(
        f"PPO through training.ppo, {args.iters} measured iterations, {args.repeats} rounds, OMP_NUM_THREADS="
        f"{os.environ.get('OMP_NUM_THREADS')}"
    )
    runs: dict[str, list[dict[str, float]]] = {name: [] for name, _ in rows}
    failed: set[str] = set()
    for _ in range(args.repeats):
        for name, make in rows:
            if name in failed:
                continue
            try:
                runs[name].append(measure(make, args.iters))
            except Exception as exc:  # noqa: BLE001 - reported, the others still run; the exit status says so
                print(f"{name}: failed ({type(exc).__name__}: {exc})")
                failed.add(name)
    res = {name: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for name, rs in runs.items() if rs}
    print(f"{unit}-steps per second of process CPU time, median of the rounds (wall-clock in brackets)")
    print(f"{'contender':64s} {'slots':>5s} {'rollout':>22s} {'overall':>22s} {'update %':>9s}")
    for name, r in res.items():
        print(
            f"{name:64s} {int(r['slots']):5d} {r['rollout']:10,.0f} [{r['wall_rollout']:9,.0f}]"
            f" {r['overall']:10,.0f} [{r['wall_overall']:9,.0f}] {100 * r['update_fraction']:8.0f}%"
        )
    base = rows[0][0]
    print(f"{base} against each, median over the rounds of the ratio within a round (the drift cancels):")
    for name, _ in rows[1:]:
        if base in res and name in res:
            pairs = list(zip(runs[base], runs[name], strict=False))

            def ratio(key: str, pairs: list[tuple[dict[str, float], dict[str, float]]] = pairs) -> float:
                return float(np.median([a[key] / b[key] for a, b in pairs]))

            print(
                f"  / {name}: overall {ratio('overall'):.2f}x CPU time, {ratio('wall_overall'):.2f}x wall-clock "
                f"(rollouts {ratio('rollout'):.2f}x)"
            )
    if failed:
        print(
            f"error: {len(failed)} of {len(rows)} contenders failed: {', '.join(sorted(failed))}",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
