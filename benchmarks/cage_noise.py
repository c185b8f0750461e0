"""How precise must a clone of a formation be? ``cage`` with independent Gaussian noise on its commands.

Plays ``cage`` against navfn k = 10 on the red-team suite's held-out swarm4 starts, its executed command over
the cap perturbed by noise of standard deviation ``sigma`` per component each step, and prints the capture
rate per sigma (docs/learned-red-team.md, "The cage clone diagnostic"):

    python benchmarks/cage_noise.py --starts 50
"""

from __future__ import annotations

import argparse
import os


def main() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numpy as np

    from navgame.game.rollout import rollout
    from navgame.game.scenarios import make
    from navgame.policies import Adversary, make_adversary
    from navgame.policies.learned import command_over_cap
    from navgame.sim import CAPTURE

    class Noisy(Adversary):
        def __init__(self, base: str, sigma: float) -> None:
            self.base, self.sigma = make_adversary(base), sigma
            self.rng = np.random.default_rng(0)

        def reset(self, sim):  # type: ignore[no-untyped-def]
            self.base.reset(sim)

        def act(self, sim):  # type: ignore[no-untyped-def]
            a = command_over_cap(sim, self.base.act(sim))
            return (a + self.sigma * self.rng.standard_normal(a.shape)) * sim.v_obstacle_max[:, None, None]

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--starts", type=int, default=50)
    p.add_argument("--controller", default="navfn:k=10")
    a = p.parse_args()
    seeds = 777_000_000 + np.arange(a.starts)
    for ratio in (2.82842712475, 4.0):
        sc = make("swarm4", speed_ratio=ratio, horizon=1200)
        row = [
            f"sigma {s}: {np.mean(rollout(sc, a.controller, Noisy('cage', s), seeds).outcome == CAPTURE):.2f}"
            for s in (0.0, 0.02, 0.05, 0.1, 0.2)
        ]
        print(f"ratio {ratio:.3g}: capture rate " + ", ".join(row), flush=True)


if __name__ == "__main__":
    main()
