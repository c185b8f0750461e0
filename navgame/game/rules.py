"""The rules of the game, defined once: rewards, termination and infos, for every world of a batch.

Used by the PettingZoo env (a batch of one) and both SB3 VecEnvs, so a policy trained on one sees the same game
on the other.

==========================  ==============  =========================================================
event                       robot           each obstacle
==========================  ==============  =========================================================
capture                     ``+1``          ``-1``
collision                   ``-c``          ``+collision_reward`` (default 1; 0 rewards blocking only)
timeout / running           ``0``           ``0``
shaping (every step)        ``-s dphi``     ``+s dphi``, ``s = reward_shaping``, ``dphi = phi_t - phi_{t-1}``
==========================  ==============  =========================================================

``c = collision_penalty`` (default 1; robots trained to be safe use more, e.g. ``navgame train-robot
--collision-penalty 10``).

Shaping is potential-based (Ng et al. 1999, ``gamma = 1``): ``phi`` is the navigation function at the robot
(``SimState.phi``: 0 at the target, 1 on obstacles and the boundary), so summed over an episode it telescopes
to ``s (phi_T - phi_0)`` and leaves the optimal policies of the undiscounted game unchanged.

**terminated**: capture or collision. **truncated**: timeout (the horizon is part of the game: a timeout
means the robot was blocked; it is reported as truncation, as Gymnasium's time limits are).

Infos are numbers only (torchrl builds its specs from them): ``outcome`` is an :class:`navgame.sim.Outcome`
code (``OUTCOME_NAMES`` maps it to its name), ``collided_with`` (-1 none, 0 the boundary, ``j + 1`` obstacle
``j``), ``min_clearance`` (world units), ``phi``, ``t``, ``steps``, ``is_capture``, ``is_collision``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.sim import CAPTURE, COLLISION, RUNNING, TIMEOUT, SimState

__all__ = ["Rules", "INFO_KEYS"]

FloatArray = NDArray[np.float64]

INFO_KEYS = ("outcome", "collided_with", "min_clearance", "phi", "t", "steps", "is_capture", "is_collision")
"""The keys of every info dict, in order."""


@dataclass(frozen=True)
class Rules:
    """Rewards and episode ends (see the module docstring); ``collision_reward``, ``reward_shaping`` and
    ``collision_penalty`` are the game's settings."""

    collision_reward: float = 1.0
    """The obstacles' reward when the robot collides."""
    reward_shaping: float = 0.0
    """Weight ``s`` of the potential-based shaping term (0: off)."""
    collision_penalty: float = 1.0
    """The robot's loss when it collides (its reward is ``+1`` for a capture, ``-collision_penalty`` for a
    collision)."""

    def __post_init__(self) -> None:
        for name in ("collision_reward", "reward_shaping", "collision_penalty"):
            v = getattr(self, name)
            if not isinstance(v, int | float) or not math.isfinite(float(v)):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))

    # Every method is plain arithmetic and comparison, so it takes a batch's arrays (B,) (the VecEnvs) or one
    # world's Python numbers (the PettingZoo env, where numpy's per-call overhead would dominate a step).

    def obstacle_reward(self, outcome: Any, phi: Any, phi_prev: Any) -> Any:
        """Each world's reward to each of its obstacles for the step that ended in ``outcome``."""
        shaped = self.reward_shaping * (phi - phi_prev)
        return shaped - (outcome == CAPTURE) + self.collision_reward * (outcome == COLLISION)

    def robot_reward(self, outcome: Any, phi: Any, phi_prev: Any) -> Any:
        """Each world's reward to the robot."""
        hit = self.collision_penalty * (outcome == COLLISION)
        return -self.reward_shaping * (phi - phi_prev) + (outcome == CAPTURE) - hit

    @staticmethod
    def terminated(outcome: Any) -> Any:
        """Capture or collision."""
        return (outcome == CAPTURE) | (outcome == COLLISION)

    @staticmethod
    def truncated(outcome: Any) -> Any:
        """Timeout."""
        return outcome == TIMEOUT

    @staticmethod
    def done(outcome: Any) -> Any:
        """The episode has ended."""
        return outcome != RUNNING

    @staticmethod
    def info(state: SimState, b: int) -> dict[str, float | int]:
        """World ``b``'s info dict (numbers only; see the module docstring)."""
        o = int(state.outcome[b])
        return {
            "outcome": o,
            "collided_with": int(state.collided_with[b]),
            "min_clearance": float(state.min_clearance[b]),
            "phi": float(state.phi[b]),
            "t": float(state.t[b]),
            "steps": int(state.steps[b]),
            "is_capture": float(o == CAPTURE),
            "is_collision": float(o == COLLISION),
        }
