"""A third-party adversary, outside the navgame package: every obstacle runs at the robot.

Use it by its module path wherever an adversary spec goes (from this folder, or with it on PYTHONPATH):

    navgame bench --config chaser.toml --jobs 2
"""

from dataclasses import dataclass

import numpy as np

from navgame.policies import Adversary


@dataclass
class Chaser(Adversary):
    """Every obstacle heads straight for the robot at ``gain`` times its world's speed cap."""

    gain: float = 1.0
    name = "chaser"

    def act(self, sim):  # type: ignore[no-untyped-def]
        s = sim.state
        d = s.robot[:, None, :] - s.obstacles
        d /= np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
        return self.gain * sim.v_obstacle_max[:, None, None] * d
