"""Score any robot against the final pool of a ``navgame robot-league`` run, on the league's own evaluation
starts and ratios, as the league scores its robots: each member's capture rate per ratio and the robot's
worst case (its lowest mean capture rate over the members). Use it for controls, e.g. a robot fine-tuned as
long without the league's learned adversaries:

    python studies/league_pool_score.py runs/robot_league_long ppo:runs/robot_league_control/model.zip
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import torch

from training.league import Member, evaluate_pool


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread for the small MLPs; a user setting wins
    if os.environ["OMP_NUM_THREADS"] == "1":
        torch.set_num_threads(1)  # torch was imported (with training.league) before this was set
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("league", help="the --out DIR of navgame robot-league or navgame league (league.json)")
    p.add_argument("robots", nargs="+", help="robot specs, e.g. ppo:PATH/model.zip navfn:k=10")
    a = p.parse_args()
    summary = json.loads((Path(a.league) / "league.json").read_text())
    first, last = (int(x) for x in summary["eval_seeds"].split(".."))
    ratios = summary.get("eval_speed_ratios", summary.get("eval_ratios"))  # its name before 2026-12-24
    for robot in a.robots:
        # the pool's entries: {"adversary": spec, ...}; a spec alone in a robot-league before 2026-12-24
        specs = [m if isinstance(m, str) else m["adversary"] for m in summary["pool"]]
        pool = [Member(spec, "pool") for spec in specs]
        evaluate_pool(pool, robot, summary["scenario"], ratios, last - first + 1, summary.get("horizon"))
        print(robot)
        for m in pool:
            assert m.results is not None
            rates = " ".join(f"{m.results[r].capture_rate:.2f}" for r in ratios)
            print(f"  {m.mean_capture:.3f}  ({rates} at {ratios})  {m.spec}")
        print(f"  worst case {min(m.mean_capture for m in pool):.3f}")


if __name__ == "__main__":
    main()
