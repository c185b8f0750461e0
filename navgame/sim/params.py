"""Simulator parameters and the kernel's named contracts: outcomes, kinematics, robot and target laws.

Everything the numba kernel and the Python layers agree on is named here once: the outcome codes written into
``SimState.outcome`` (:class:`Outcome`), the kinematics (:class:`Kinematics`), the robot laws the kernel runs
at every substep (:class:`RobotLaw`) and the target motions it tracks (:class:`TargetLaw`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from enum import IntEnum
from typing import Any

__all__ = [
    "SimParams",
    "Outcome",
    "RUNNING",
    "CAPTURE",
    "COLLISION",
    "TIMEOUT",
    "OUTCOME_NAMES",
    "Kinematics",
    "RobotLaw",
    "TargetLaw",
    "CONTACT",
    "STALL",
    "KINEMATIC_NAMES",
    "DEFAULT_K",
]

DEFAULT_K: float = 10.0
"""The navigation function's default k: the navfn controller's, the reported phi's, the safety filter's and
the look-ahead models' when nothing says otherwise (written once, here)."""


class Outcome(IntEnum):
    """How a world's episode stands; the integer is what ``SimState.outcome`` and env infos hold."""

    RUNNING = 0
    CAPTURE = 1
    """The robot reached the target sphere's surface (within ``capture_tol``)."""
    COLLISION = 2
    """The robot entered an obstacle or left the workspace (``collided_with``: 0 boundary, ``j + 1`` obstacle j)."""
    TIMEOUT = 3
    """Neither within the horizon: the robot was blocked."""


RUNNING, CAPTURE, COLLISION, TIMEOUT = (int(o) for o in Outcome)
OUTCOME_NAMES: dict[int, str] = {int(o): o.name.lower() for o in Outcome}
"""Outcome code -> name (``1 -> "capture"``)."""


class Kinematics(IntEnum):
    """The robot's kinematics: a single integrator, or a unicycle steered by feedback linearization."""

    SINGLE = 0
    UNICYCLE = 1


class RobotLaw(IntEnum):
    """Robot feedback laws evaluated inside the kernel at every substep (``EXTERNAL``: a velocity per step;
    ``FILTERED``: a velocity per step passed through the navigation-function safety filter at every substep,
    see :class:`navgame.policies.controllers.SafetyFilter`)."""

    NAVFN = 0
    POTENTIAL_FIELD = 1
    GREEDY = 2
    EXTERNAL = 3
    FILTERED = 4

    @property
    def takes_velocity(self) -> bool:
        """Does the controller give a velocity per step (``velocity(sim)``)?"""
        return self in (RobotLaw.EXTERNAL, RobotLaw.FILTERED)


class TargetLaw(IntEnum):
    """Target reference trajectories tracked inside the kernel."""

    STATIC = 0
    CIRCLE = 1
    OSCILLATE = 2
    WAYPOINTS = 3


CONTACT = 1e-8
"""Contact distance, relative to rho0: a robot this close to a surface has collided. The substep bounds
slow a robot geometrically as it nears a surface, so a law that drives into an obstacle (greedy, say) would
otherwise stall a hair's breadth away instead of being counted; the navigation function's repulsive layer
(about 0.15/k thick) stays far above it for any k up to 1e6."""
STALL = 1e-6
"""A robot whose substep budget ran out while its law drives it into a surface closer than this (relative to
rho0, along its motion) has reached it: a collision. The navigation function points out of its repulsive
layer, so this does not apply to it for k up to 1e5."""


KINEMATIC_NAMES: dict[str, Kinematics] = {"single": Kinematics.SINGLE, "unicycle": Kinematics.UNICYCLE}
"""``SimParams.kinematics`` names."""


@dataclass(frozen=True)
class SimParams:
    """Geometry, speeds and integration settings shared by every world of a batch.

    ``speed_ratio`` is not a field: it is ``v_robot_max / v_obstacle_max`` (see :meth:`with_speed_ratio`).
    """

    rho0: float = 1.0
    obstacle_radii: tuple[float, ...] = (0.2, 0.2)
    target_radius: float = 0.1
    n: int = 2
    dt: float = 0.05
    horizon: int = 1000
    v_robot_max: float = 0.3
    v_obstacle_max: float = 0.1
    v_target_max: float = 0.05
    separation: float = 0.02
    capture_tol: float = 1e-3
    max_substeps: int = 4096
    substep_fraction: float = 0.5
    kinematics: str = "single"
    lookahead: float = 0.02
    omega_max: float = 8.0
    capture_ends: bool = True
    """``False``: tracking mode, a capture is recorded (``SimState.capture_time``) and the robot goes on
    tracking the moving target until the horizon (the outcome is then ``CAPTURE`` if it ever captured) or a
    collision. The benchmark and the envs keep capture as the terminal event by default."""
    report_k: float = DEFAULT_K
    """k used to report phi (state ``phi``) whatever the controller is.

    The navigation function is always evaluated on the world scaled to ``rho0 = 1`` (phi is not
    scale-invariant: in centimetres ``J`` is ``1e8`` times larger), so a given k means the same in every
    scenario. ``navgame certify`` reports the provable k for the world in its own units and scaled."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacle_radii", tuple(float(r) for r in self.obstacle_radii))
        checks = {
            "rho0": self.rho0 > 0,
            "target_radius": 0 < self.target_radius < self.rho0,
            "n": self.n in (2, 3),
            "dt": self.dt > 0,
            "horizon": self.horizon >= 1,
            "v_robot_max": self.v_robot_max > 0,
            "v_obstacle_max": self.v_obstacle_max >= 0,
            "v_target_max": self.v_target_max >= 0,
            "separation": self.separation >= 0,
            "capture_tol": self.capture_tol > 0,
            "max_substeps": self.max_substeps >= 1,
            "substep_fraction": 0 < self.substep_fraction < 1,
            "lookahead": self.lookahead > 0,
            "omega_max": self.omega_max > 0,
            "report_k": self.report_k >= 1,
        }
        for name, ok in checks.items():
            val = getattr(self, name)
            if not ok or (isinstance(val, float) and not math.isfinite(val)):
                raise ValueError(f"SimParams.{name} = {val!r} is out of range; see the SimParams docstring")
        if any(not (r > 0 and math.isfinite(r)) for r in self.obstacle_radii):
            raise ValueError(f"obstacle radii must be finite and > 0, got {self.obstacle_radii}")
        if self.kinematics not in KINEMATIC_NAMES:
            raise ValueError(f"kinematics must be one of {sorted(KINEMATIC_NAMES)}, got {self.kinematics!r}")

    @property
    def m(self) -> int:
        """Number of obstacles."""
        return len(self.obstacle_radii)

    @property
    def speed_ratio(self) -> float:
        """``v_robot_max / v_obstacle_max`` (inf for immobile obstacles)."""
        return self.v_robot_max / self.v_obstacle_max if self.v_obstacle_max > 0 else math.inf

    def with_speed_ratio(self, ratio: float) -> SimParams:
        """Same robot speed cap, obstacle speed cap set to ``v_robot_max / ratio``.

        The benchmark's rule: the robot's speed (and so the time it needs to cross the workspace) is the same at
        every ratio, so a horizon of fixed length means the same at every ratio and a timeout means *blocked*.
        """
        if not (ratio > 0 and math.isfinite(ratio)):
            raise ValueError(f"speed ratio must be a positive finite number, got {ratio}")
        return replace(self, v_obstacle_max=self.v_robot_max / ratio)

    def replace(self, **changes: Any) -> SimParams:
        """A copy with fields replaced; unknown names are an error."""
        names = {f.name for f in fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise TypeError(f"unknown SimParams field(s) {sorted(unknown)}; known: {sorted(names)}")
        return replace(self, **changes)
