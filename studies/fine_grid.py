"""Capture rate on a fine ratio grid and its model-free 50 % crossing, to check a suite's logistic thresholds.

The suites fit a logistic to a coarse (sqrt 2) grid; on curves with a long low tail that fit sits below the
empirical crossing. This script runs the same held-out starts (base seed 777, as the red-team, baselines and
robots suites) on a fine grid and prints each rate and the crossing by linear interpolation between the two
grid ratios it falls between:

    python studies/fine_grid.py --controllers ppo:baselines/models/ppo_robot_nf_swarm4.zip navfn:k=2 \\
        --adversaries widecup cupguard --ratios 2.4 2.8 3.0 3.2 3.4 3.6 4.0 4.5 --starts 100
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from navgame.bench.config import SEED_STRIDE
from navgame.game.rollout import rollout
from navgame.game.scenarios import make


def add_start_arguments(p: argparse.ArgumentParser) -> None:
    """``--starts``, ``--seed`` and ``--horizon``: the held-out starts of the suites (base seed 777) and their
    1200-step horizon (also used by ``portfolio_choices.py``)."""
    p.add_argument("--starts", type=int, default=100)
    p.add_argument(
        "--seed", type=int, default=777, help="base seed: starts seed * 1,000,000 + e (default 777)"
    )
    p.add_argument("--horizon", type=int, default=1200)


def start_seeds(a: argparse.Namespace) -> np.ndarray:
    """The episode seeds of :func:`add_start_arguments`' starts."""
    return a.seed * SEED_STRIDE + np.arange(a.starts)


def crossing(ratios: list[float], rates: list[float]) -> str:
    """The first ratio where the rate reaches 0.5, interpolated linearly on log ratio; '<' or '>' if none."""
    if rates[0] >= 0.5:
        return f"< {ratios[0]:g}"
    for (r0, p0), (r1, p1) in zip(zip(ratios, rates), zip(ratios[1:], rates[1:])):
        if p0 < 0.5 <= p1:
            f = (0.5 - p0) / (p1 - p0)
            return f"{np.exp(np.log(r0) + f * (np.log(r1) - np.log(r0))):.2f}"
    return f"> {ratios[-1]:g}"


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread (the machine is shared); a setting wins
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="swarm4")
    p.add_argument("--controllers", nargs="+", required=True)
    p.add_argument("--adversaries", nargs="+", required=True)
    p.add_argument("--speed-ratios", "--ratios", dest="ratios", nargs="+", type=float, required=True)
    add_start_arguments(p)
    a = p.parse_args()
    seeds = start_seeds(a)
    ratios = sorted(a.ratios)
    for ctrl in a.controllers:
        for adv in a.adversaries:
            rates = []
            for r in ratios:
                ep = rollout(make(a.scenario, speed_ratio=r, horizon=a.horizon), ctrl, adv, seeds)
                rates.append(ep.captures / len(ep))
            cells = " ".join(f"{r:g}:{c:.2f}" for r, c in zip(ratios, rates))
            print(f"{ctrl} vs {adv}: {cells}  crossing {crossing(ratios, rates)}", flush=True)


if __name__ == "__main__":
    main()
