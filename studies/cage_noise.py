"""How precise must a clone of a formation be? ``cage`` with noise on its commands or on its references.

Plays ``cage`` against navfn k = 10 on the red-team suite's held-out swarm4 starts and prints the capture rate
per noise level (docs/learned-red-team.md, "The cage clone diagnostic"), for three kinds of error:

- ``command``: independent Gaussian noise of standard deviation ``sigma`` (over the cap) per component on
  the executed command, each step (a noisy velocity policy);
- ``fresh reference``: noise of ``sigma`` (over rho0) per component on the point each obstacle tracks, drawn
  anew each step;
- ``fixed reference``: one offset of ``sigma`` (over rho0) per obstacle and start, kept for the whole game
  (the systematic error of a fitted reference policy).

    python studies/cage_noise.py --starts 50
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
    from navgame.policies.adversaries import command_over_cap, track
    from navgame.sim import CAPTURE

    class Noisy(Adversary):
        """``base`` with noise ``sigma`` of one kind (module docstring)."""

        def __init__(self, base: str, sigma: float, kind: str) -> None:
            self.base, self.sigma, self.kind = make_adversary(base), sigma, kind
            self.rng = np.random.default_rng(0)

        def reset(self, sim):  # type: ignore[no-untyped-def]
            self.base.reset(sim)
            self.offset = self.sigma * self.rng.standard_normal(sim.state.obstacles.shape)

        def act(self, sim):  # type: ignore[no-untyped-def]
            v = np.asarray(self.base.act(sim), np.float64)
            if self.kind == "command":
                a = command_over_cap(sim, v)
                return (a + self.sigma * self.rng.standard_normal(a.shape)) * sim.v_obstacle_max[
                    :, None, None
                ]
            ref = sim.state.obstacles + v * sim.params.dt  # the point cage tracks (it is a one-step tracker)
            if self.kind == "fixed reference":
                return track(sim, ref + self.offset)
            return track(sim, ref + self.sigma * self.rng.standard_normal(ref.shape))

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--starts", type=int, default=50)
    p.add_argument("--controller", default="navfn:k=10")
    p.add_argument("--base", default="cage", help="the one-step-tracking strategy to perturb (default cage)")
    a = p.parse_args()
    seeds = 777_000_000 + np.arange(a.starts)
    levels = {
        "command": (0.0, 0.02, 0.05, 0.1, 0.2),
        "fresh reference": (0.0, 0.0025, 0.005, 0.01),
        "fixed reference": (0.0, 0.0025, 0.005, 0.01, 0.02),
    }
    for ratio in (2.82842712475, 4.0):
        sc = make("swarm4", speed_ratio=ratio, horizon=1200)
        for kind, sigmas in levels.items():
            row = [
                f"{s}: {np.mean(rollout(sc, a.controller, Noisy(a.base, s, kind), seeds).outcome == CAPTURE):.2f}"
                for s in sigmas
            ]
            print(f"ratio {ratio:.3g}, {kind} noise sigma -> capture rate: " + ", ".join(row), flush=True)


if __name__ == "__main__":
    main()
