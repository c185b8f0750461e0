"""Which variants of the red team's strategies would add blocks to the portfolio, on TRAINING starts.

Plays every default member of the portfolio and every candidate variant alone from the same starts (default
base seed 5: starts 5,000,000 + e, disjoint from the suites' held-out 777,000,000 + e) and prints, per
candidate, how many starts it blocks that no default member blocks (the portfolio planned once blocks exactly
the union of its members' blocks):

    python studies/portfolio_variants.py --controller navfn:k=1000 --ratio 4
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

CANDIDATES = (
    "cage:alpha=0.6 cage:alpha=1.0 cage:alpha=1.2 cage:lead=0.3 cage:ring_margin=0.02 cage:gap_margin=0.02 "
    "cage:clear=0.05 intercept:lead=0.5 intercept:lead=2 intercept:tmax=4 cupguard:gap_margin=0.02 "
    "widecup:gap_margin=0.12 guard:lead=0.3 hugguard:follow=0.5 hugguard:lead=0.3 shieldcup:alpha=0.8 "
    "shieldcup:alpha=1.6 swarm blocker snare"
).split()


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")  # one thread (the machine is shared); a setting wins
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="swarm4")
    p.add_argument("--controller", required=True)
    p.add_argument("--ratio", type=float, required=True)
    p.add_argument("--candidates", nargs="+", default=list(CANDIDATES))
    add_start_arguments(p)
    p.set_defaults(seed=5)
    a = p.parse_args()
    seeds = start_seeds(a)
    sc = make(a.scenario, speed_ratio=a.ratio, horizon=a.horizon)
    blocks = {}
    for spec in Portfolio().specs + a.candidates:
        t0 = time.perf_counter()
        blocks[spec] = rollout(sc, a.controller, spec, seeds).outcome != CAPTURE
        print(
            f"{spec:26s} blocks {int(blocks[spec].sum()):3d} ({time.perf_counter() - t0:.0f} s)", flush=True
        )
    union = np.any([blocks[s] for s in Portfolio().specs], axis=0)
    print(f"the default members block {int(union.sum())} of {len(seeds)} starts (seeds from {seeds[0]})")
    for spec in a.candidates:
        print(f"  + {spec:26s} adds {int((blocks[spec] & ~union).sum())}")


if __name__ == "__main__":
    main()
