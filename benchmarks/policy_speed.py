"""Episodes per second of bench cells with learned policies: the fast path against SB3's ``predict``.

Cells (each one :func:`navgame.game.rollout.rollout` batch of ``--episodes`` starts, as a bench chunk runs
them; swarm4, ratio 4, horizon 1200 by default):

==============================================  ==================================================================
cell                                            what it measures
==============================================  ==================================================================
navfn k=10 vs cage                              the reference: a kernel-law robot against a scripted adversary
PPO robot vs cage (fast / predict)              ``ppo:baselines/models/ppo_robot_swarm4.zip``
navfn k=10 vs switch                            the residual's base alone (what its correction adds to)
navfn k=10 vs residual (fast / predict)         ``ppo:training/models/resid_k10.zip`` (a residual on ``switch``)
==============================================  ==================================================================

"fast" is what navgame runs (:class:`navgame.policies.inference.MeanActions`); "predict" is the path before it,
kept here only as the baseline: ``model.predict(obs, deterministic=True)`` per step (the adversary's policy
as a callable, the robot's velocity as it was computed). Both must give the same episodes; the script checks
it and fails otherwise. Every cell runs in ``--repeats`` interleaved rounds and its best round is reported
(wall time, and episodes per second of the process's CPU time, which a shared machine disturbs less).

Usage::

    nice python benchmarks/policy_speed.py                 # about 1 minute on an idle core
    python benchmarks/policy_speed.py --episodes 40 --repeats 1
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import fields
from typing import Any

import numpy as np

from baselines.ppo_robot import PPORobotController, robot_action_to_velocity
from navgame.game.rollout import Episodes, rollout
from navgame.game.scenarios import make
from navgame.policies import make_adversary, make_controller
from navgame.policies.learned import PolicyAdversary, load_sb3_model, residual_gated, residual_of
from navgame.sim import BatchSim
from navgame.sim.observations import robot_observations

ROBOT = "baselines/models/ppo_robot_swarm4.zip"
RESIDUAL = "training/models/resid_k10.zip"


def predict_adversary(path: str) -> PolicyAdversary:
    """``ppo:PATH`` through ``model.predict`` every step (the baseline)."""
    model = load_sb3_model(path, "")

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.asarray(model.predict(obs, deterministic=True)[0])

    stored = residual_of(model)
    if stored is None:
        return PolicyAdversary(policy, name=f"ppo:{path}")
    return PolicyAdversary(
        policy, name=f"ppo:{path}", base=stored[0], residual_scale=stored[1], gate=residual_gated(model)
    )


class PredictRobot(PPORobotController):
    """The PPO robot's velocity computed as before the fast path, through ``model.predict`` (the baseline)."""

    def velocity(self, sim: BatchSim) -> np.ndarray:
        s = sim.state
        cur = s.obstacle_velocity.copy()
        prev = self._prev_ov
        if prev is None or prev.shape != cur.shape:
            prev = np.zeros_like(cur)
        prev[s.steps == 0] = 0.0
        s.obstacle_velocity[:] = prev
        try:
            obs = robot_observations(sim, self.nf_k, self.slots)
        finally:
            s.obstacle_velocity[:] = cur
        self._prev_ov = cur
        action, _ = self.model.predict(obs, deterministic=True)
        v = robot_action_to_velocity(np.asarray(action).reshape(obs.shape[0], sim.params.n), sim.v_robot_max)
        v[sim.done] = 0.0
        return v


def cells() -> list[tuple[str, Any, Any]]:
    """(name, controller, adversary) of every measured cell."""
    return [
        ("navfn k=10 vs cage", make_controller("navfn:k=10"), make_adversary("cage")),
        ("PPO robot vs cage, fast", PPORobotController(ROBOT), make_adversary("cage")),
        ("PPO robot vs cage, predict", PredictRobot(ROBOT), make_adversary("cage")),
        ("navfn k=10 vs switch", make_controller("navfn:k=10"), make_adversary("switch")),
        ("navfn k=10 vs residual, fast", make_controller("navfn:k=10"), make_adversary(f"ppo:{RESIDUAL}")),
        ("navfn k=10 vs residual, predict", make_controller("navfn:k=10"), predict_adversary(RESIDUAL)),
    ]


def same(a: Episodes, b: Episodes) -> bool:
    """Whether two batches of episodes are identical, bit for bit."""
    return all(np.array_equal(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=100, help="starts per cell (one batch)")
    ap.add_argument("--ratio", type=float, default=4.0)
    ap.add_argument("--horizon", type=int, default=1200)
    ap.add_argument("--scenario", default="swarm4")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved rounds; the best is reported")
    ap.add_argument("--threads", type=int, default=1, help="torch threads")
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    sc = make(args.scenario, speed_ratio=args.ratio, horizon=args.horizon)
    seeds = np.arange(args.episodes, dtype=np.int64)
    todo = cells()
    run: Callable[[Any, Any], Episodes] = lambda c, a: rollout(sc, c, a, seeds)  # noqa: E731
    for _, c, a in todo:  # warm-up: numba's caches, torch's first calls
        rollout(sc, c, a, seeds[:2], max_steps=20)
    best = {name: float("inf") for name, _, _ in todo}
    cpu = dict(best)
    results: dict[str, Episodes] = {}
    for _ in range(args.repeats):
        for name, c, a in todo:
            t0, c0 = time.perf_counter(), time.process_time()
            results[name] = run(c, a)
            best[name] = min(best[name], time.perf_counter() - t0)
            cpu[name] = min(cpu[name], time.process_time() - c0)
    print(
        f"{args.scenario}, ratio {args.ratio:g}, horizon {args.horizon}, {args.episodes} episodes per cell, "
        f"best of {args.repeats}; torch {torch.__version__}, {torch.get_num_threads()} thread(s)"
    )
    rate = {name: args.episodes / t for name, t in best.items()}
    cpu_rate = {name: args.episodes / t for name, t in cpu.items()}
    ref, cpu_ref = rate["navfn k=10 vs cage"], cpu_rate["navfn k=10 vs cage"]
    print(
        f"\n{'cell':<34} {'episodes/s':>10}  {'/ navfn vs cage':>15}  {'per CPU s':>9}  {'/ navfn vs cage':>15}"
    )
    for name, r in rate.items():
        q = cpu_rate[name]
        print(f"{name:<34} {r:>10.1f}  {r / ref:>15.2f}  {q:>9.1f}  {q / cpu_ref:>15.2f}")
    print()
    ok = True
    for what in ("PPO robot vs cage", "navfn k=10 vs residual"):
        fast, slow = f"{what}, fast", f"{what}, predict"
        identical = same(results[fast], results[slow])
        ok &= identical
        print(f"{what}: fast {rate[fast] / rate[slow]:.2f}x predict; episodes identical: {identical}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
