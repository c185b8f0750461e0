"""Which member of the portfolio blocks which start: the portfolio's capture rate on held-out starts, the member
it plays in each blocked world, and whether its forecasts matched the played outcomes.

    python studies/portfolio_choices.py --controller navfn:k=10 --ratio 4
    python studies/portfolio_choices.py --controller navfn:k=10 --ratio 4 --members cage+intercept+trap+snare
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from fine_grid import add_start_arguments, start_seeds  # the script beside this one

from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies.portfolio import Portfolio
from navgame.sim import CAPTURE


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread (the machine is shared); a setting wins
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="swarm4")
    p.add_argument("--controller", required=True)
    p.add_argument("--ratio", type=float, required=True)
    p.add_argument("--members", default=Portfolio.members, help="'+'-separated strategies (default: its own)")
    p.add_argument("--replan", type=int, default=Portfolio.replan)
    add_start_arguments(p)
    a = p.parse_args()
    seeds = start_seeds(a)
    adv = Portfolio(members=a.members, replan=a.replan)
    t0 = time.perf_counter()
    ep = rollout(make(a.scenario, speed_ratio=a.ratio, horizon=a.horizon), a.controller, adv, seeds)
    wall = time.perf_counter() - t0
    blocked = ep.outcome != CAPTURE
    print(
        f"{a.controller} vs portfolio at ratio {a.ratio:g} ({a.scenario}, {a.starts} starts from seed "
        f"{seeds[0]}): capture {ep.captures / len(ep):.2f}, blocked {int(blocked.sum())} "
        f"(collisions {ep.collisions}), {wall:.1f} s"
    )
    counts = np.bincount(adv.choice[blocked], minlength=len(adv.specs))
    for spec, c in zip(adv.specs, counts):
        if c:
            print(f"  {spec:12s} plays {c} of the blocked worlds")
    print(f"  forecast != played outcome in {int(np.sum(adv.blocked != blocked))} of {len(ep)} worlds")


if __name__ == "__main__":
    main()
