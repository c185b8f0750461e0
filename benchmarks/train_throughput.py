"""PPO training throughput: navgame's native VecEnv vs the conventional SB3 + SuperSuit recipe, in one run.

Both sides run the same PPO (``MlpPolicy`` [64, 64], same ``n_steps``, ``batch_size``, ``n_epochs``, same
number of agent slots) on one CPU thread (``OMP_NUM_THREADS=1``):

* **native**: :class:`navgame.envs.vec.ObstacleVecEnv` on ``swarm4`` (4 obstacles per world, the navigation-function
  robot simulated in the numba kernel), ``slots / 4`` worlds in one BatchSim.
* **supersuit**: mpe2 ``simple_tag_v3`` (continuous actions; 3 chasers + 1 prey = 4 agents, observations
  padded with ``ss.pad_observations_v0``) through ``ss.pettingzoo_env_to_vec_env_v1`` and
  ``ss.concat_vec_envs_v1(..., base_class="stable_baselines3")``, ``slots / 4`` copies. It needs mpe2 1.1.1
  (the last release with ``simple_tag_v3``; the ``bench`` extra): without it the script stops with a one-line
  error and exit status 1 rather than compare against something else. ``--check-peers`` only builds the
  peer's vec env (a smoke test).
* **navgame-supersuit**: navgame's PettingZoo env (``navgame.envs.pettingzoo``) through the same recipe, the
  same game as *native*: the ratio isolates the cost of the per-world Python path.

``--side robot`` measures robot training instead (robot-steps/s, one slot per world): navgame's
:class:`navgame.envs.vec.RobotVecEnv` on swarm4 against the calibrated swarm, against the same game through the
PettingZoo env with the robot as its one agent (``robot_agent=True``, the swarm scripted) and SuperSuit.

Measured: agent-steps per second in ``collect_rollouts`` only (a callback times ``_on_rollout_start`` to
``_on_rollout_end``) and overall (rollout + PPO update), the first iteration (warm-up) dropped; in process CPU
time (everything is single-threaded, so this is what the run costs and it does not depend on what else the
machine runs) and in wall-clock time. Prints a table
and the ratios native / supersuit. Takes about a minute::

    OMP_NUM_THREADS=1 python benchmarks/train_throughput.py [--slots 64] [--n-steps 64] [--iters 4] [--side robot]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Any

import numpy as np


def _timing_callback() -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class Timing(BaseCallback):
        """Wall time of each rollout (collect_rollouts) and of each whole iteration."""

        def __init__(self, clock: Any) -> None:
            super().__init__()
            self.clock = clock
            self.rollout: list[float] = []
            self.starts: list[float] = []
            self.t_end = 0.0

        def _on_rollout_start(self) -> None:
            self.starts.append(self.clock())

        def _on_rollout_end(self) -> None:
            self.rollout.append(self.clock() - self.starts[-1])

        def _on_step(self) -> bool:
            return True

        def _on_training_end(self) -> None:
            self.t_end = self.clock()

    return Timing


def native_env(slots: int, seed: int) -> Any:
    """ObstacleVecEnv on swarm4 with ``slots`` agent slots."""
    from navgame.envs.vec import ObstacleVecEnv

    return ObstacleVecEnv(
        "swarm4", n_worlds=max(1, slots // 4), speed_ratio=3.0, reward_shaping=1.0, seed=seed
    )


def mpe2_env(slots: int, seed: int) -> Any:
    """mpe2 simple_tag_v3 through SuperSuit with ``slots`` agent slots (4 agents per copy)."""
    import supersuit as ss
    from mpe2 import simple_tag_v3

    from navgame.envs.concat import supersuit_vec_env

    pe = simple_tag_v3.parallel_env(continuous_actions=True, max_cycles=25)
    pe = ss.pad_observations_v0(pe)
    return supersuit_vec_env(pe, n_copies=max(1, slots // 4), seed=seed)


def navgame_supersuit_env(slots: int, seed: int) -> Any:
    """navgame's PettingZoo env (obstacles as agents) through SuperSuit."""
    import inspect

    from navgame.envs import pettingzoo as pz
    from navgame.envs.concat import supersuit_vec_env

    kw: dict[str, Any] = {"scenario": "swarm4", "speed_ratio": 3.0}
    params = inspect.signature(pz.parallel_env).parameters
    if "robot_agent" in params:
        kw["robot_agent"] = False
    return supersuit_vec_env(pz.parallel_env(**kw), n_copies=max(1, slots // 4), seed=seed)


def native_robot_env(slots: int, seed: int) -> Any:
    """RobotVecEnv on swarm4 against the calibrated swarm, ``slots`` worlds (one robot slot each)."""
    from navgame.envs.vec import RobotVecEnv

    return RobotVecEnv("swarm4", n_worlds=slots, adversary="swarm:nu1=3,nu2=5", speed_ratio=3.0, seed=seed)


def robot_supersuit_env(slots: int, seed: int) -> Any:
    """The same game through navgame's PettingZoo env (the robot its one agent) and SuperSuit."""
    from navgame.envs import pettingzoo as pz
    from navgame.envs.concat import supersuit_vec_env

    pe = pz.parallel_env("swarm4", robot_agent=True, adversary="swarm:nu1=3,nu2=5", speed_ratio=3.0)
    return supersuit_vec_env(pe, n_copies=slots, seed=seed)


def measure(make: Any, slots: int, n_steps: int, iters: int, batch: int, epochs: int) -> dict[str, float]:
    """Run PPO for ``iters + 1`` iterations; agent-steps/s in rollouts and overall, first iteration dropped."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)
    set_random_seed(0)
    env = make(slots, 0)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=n_steps,
        batch_size=batch,
        n_epochs=epochs,
        policy_kwargs={"net_arch": [64, 64]},
        device="cpu",
        verbose=0,
    )
    timing = _timing_callback()
    cpu, wall = timing(time.process_time), timing(time.perf_counter)
    rollout = n_steps * env.num_envs
    model.learn(total_timesteps=rollout * (iters + 1), callback=[cpu, wall])
    env.close()
    out: dict[str, float] = {"slots": env.num_envs}
    for tag, cb in (("", cpu), ("wall_", wall)):
        r = np.asarray(cb.rollout[1:])
        it = np.diff(np.asarray(cb.starts[1:] + [cb.t_end]))
        out[f"{tag}rollout_steps_per_s"] = rollout * len(r) / r.sum()
        out[f"{tag}overall_steps_per_s"] = rollout * len(it) / it.sum()
        out[f"{tag}update_fraction"] = 1.0 - r.sum() / it.sum()
    return out


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # before torch is imported (below): a user setting wins
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--slots", type=int, default=64, help="agent slots (num_envs) on each side")
    ap.add_argument("--n-steps", type=int, default=64)
    ap.add_argument("--batch-size", type=int, default=1024)
    ap.add_argument("--n-epochs", type=int, default=4)
    ap.add_argument("--iters", type=int, default=4, help="measured PPO iterations (after one warm-up)")
    ap.add_argument("--check-peers", action="store_true", help="only build the peer's vec env, then exit")
    ap.add_argument(
        "--side",
        choices=["adversary", "robot"],
        default="adversary",
        help="adversary training (obstacles as agents, against mpe2) or robot training (robot-steps/s)",
    )
    args = ap.parse_args(argv)

    try:
        import supersuit  # noqa: F401

        if args.side == "adversary":
            from mpe2 import simple_tag_v3  # noqa: F401
    except ImportError as exc:
        raise SystemExit(
            f"error: the peer needs supersuit and mpe2's simple_tag_v3 (mpe2 1.1.1; 1.2 renamed it "
            f"simple_tag_v4): {exc}; run pip install -c constraints.txt -e '.[bench]'"
        ) from None
    if args.check_peers:
        mpe2_env(4, 0).close()
        print("mpe2 simple_tag_v3 + SuperSuit: ok")
        return 0
    rows: list[tuple[str, Any]] = (
        [
            ("native ObstacleVecEnv (swarm4)", native_env),
            ("mpe2 simple_tag_v3 + SuperSuit", mpe2_env),
            ("navgame.envs.pettingzoo + SuperSuit (swarm4)", navgame_supersuit_env),
        ]
        if args.side == "adversary"
        else [
            ("native RobotVecEnv (swarm4, swarm)", native_robot_env),
            ("pettingzoo robot agent + SuperSuit (swarm4)", robot_supersuit_env),
        ]
    )
    print(
        f"PPO MlpPolicy [64,64], n_steps={args.n_steps}, batch={args.batch_size}, epochs={args.n_epochs}, "
        f"{args.slots} agent slots, {args.iters} measured iterations, OMP_NUM_THREADS="
        f"{os.environ.get('OMP_NUM_THREADS')}"
    )
    res: dict[str, dict[str, float]] = {}
    failed = []
    for name, make in rows:
        try:
            res[name] = measure(make, args.slots, args.n_steps, args.iters, args.batch_size, args.n_epochs)
        except Exception as exc:  # noqa: BLE001 - reported, the others still run; the exit status says so
            print(f"{name}: failed ({type(exc).__name__}: {exc})")
            failed.append(name)
    print(
        "agent-steps per second of process CPU time (wall-clock in brackets: it depends on the machine's load)"
    )
    print(f"{'env':46s} {'slots':>5s} {'rollout steps/s':>22s} {'overall steps/s':>22s} {'update %':>9s}")
    for name, r in res.items():
        print(
            f"{name:46s} {int(r['slots']):5d} {r['rollout_steps_per_s']:10,.0f} [{r['wall_rollout_steps_per_s']:9,.0f}]"
            f" {r['overall_steps_per_s']:10,.0f} [{r['wall_overall_steps_per_s']:9,.0f}]"
            f" {100 * r['update_fraction']:8.0f}%"
        )
    base = rows[0][0]
    for name, _ in rows[1:]:
        if base in res and name in res:
            a, b = res[base], res[name]
            print(
                f"native / {name}: rollout {a['rollout_steps_per_s'] / b['rollout_steps_per_s']:.1f}x, "
                f"overall {a['overall_steps_per_s'] / b['overall_steps_per_s']:.1f}x (CPU time); wall-clock "
                f"{a['wall_rollout_steps_per_s'] / b['wall_rollout_steps_per_s']:.1f}x, "
                f"{a['wall_overall_steps_per_s'] / b['wall_overall_steps_per_s']:.1f}x"
            )
    if failed:
        print(f"error: {len(failed)} of {len(rows)} contenders failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
