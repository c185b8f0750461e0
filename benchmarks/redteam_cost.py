"""Cost per episode of each red-team member against a scripted strategy's, in one run (CPU time, one core).

Plays each adversary on the same held-out starts of one cell (in one batch, as a bench chunk) and prints CPU
seconds per episode (its model loaded before the clock starts), the ratio to the first adversary (the
reference) measured in the same process, CPU milliseconds per step of the batch (the batch steps until its
longest episode ends, and an episode that blocks runs the whole horizon whatever plays it: a cost per step
near ``static``'s, an adversary that computes nothing, is the simulator's and the robot's own), and the
starts each blocks:

    python benchmarks/redteam_cost.py --controller navfn:k=10 --ratio 4 --starts 20
    python benchmarks/redteam_cost.py --adversaries cage portfolio_snare falsify redteam
    python benchmarks/redteam_cost.py --starts 50 --adversaries portfolio_snare ppo:training/models/redteam_joint.zip
"""

from __future__ import annotations

import argparse
import os
import time


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numpy as np

    from navgame.game.rollout import rollout
    from navgame.game.scenarios import make
    from navgame.policies import make_adversary
    from navgame.sim import CAPTURE

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="swarm4")
    p.add_argument("--controller", default="navfn:k=10")
    p.add_argument("--ratio", type=float, default=4.0)
    p.add_argument("--starts", type=int, default=20, help="episodes (held-out starts of seed 777)")
    p.add_argument(
        "--seed", type=int, default=777, help="base seed: episodes seed * 1e6 + e, as navgame bench"
    )
    p.add_argument("--horizon", type=int, default=1200)
    p.add_argument(
        "--adversaries",
        nargs="+",
        default=["cage", "portfolio", "portfolio_snare", "falsify", "redteam"],
        help="adversary specs (the first is the reference)",
    )
    a = p.parse_args()
    seeds = a.seed * 1_000_000 + np.arange(a.starts)
    sc = make(a.scenario, speed_ratio=a.ratio, horizon=a.horizon)
    rollout(sc, a.controller, "cage", seeds[:2])  # compile the kernels before timing
    print(f"{a.controller} on {a.scenario} at ratio {a.ratio:g}, {a.starts} starts from seed {seeds[0]}:")
    ref = None
    for spec in a.adversaries:
        adv = make_adversary(spec)  # built (a model loaded) before the clock starts
        rollout(sc, a.controller, adv, seeds[:1], max_steps=2)
        t0 = time.process_time()
        ep = rollout(sc, a.controller, adv, seeds)
        cpu = (time.process_time() - t0) / a.starts
        ref = cpu if ref is None else ref
        blocked = np.flatnonzero(ep.outcome != CAPTURE)
        frac = f"1/{ref / cpu:,.0f}" if cpu < ref else f"{cpu / ref:.1f}x"
        per_step = cpu * a.starts / max(int(ep.steps.max()), 1) * 1e3
        print(
            f"  {spec:18s} {cpu:8.4f} CPU s/episode  {frac:>8s} of the reference's  "
            f"{per_step:6.3f} ms/batch step ({int(ep.steps.max())} steps)   "
            f"blocks {blocked.size:3d}: {blocked.tolist()}"
        )


if __name__ == "__main__":
    main()
