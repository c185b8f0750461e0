"""Target motions that ignore the robot: static, circular, oscillating, random waypoints.

Each is a spec string (``"circle:radius=0.2,speed=0.05"``) or an object; the simulator tracks the reference
trajectory at no more than ``v_target_max`` and the target yields (waits) rather than touch an obstacle.
Lengths given as options are in units of the workspace radius ``rho0``; speeds default to
``v_target_max`` of the scenario.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.core import rng
from navgame.sim import SimParams, TargetLaw

__all__ = [
    "TargetMotion",
    "StaticTarget",
    "CircularTarget",
    "OscillatingTarget",
    "WaypointTarget",
    "make_target_motion",
]

FloatArray = NDArray[np.float64]
Setup = tuple[TargetLaw, FloatArray, FloatArray]


class TargetMotion:
    """Base class: :meth:`setup` returns the kernel's (mode, per-world params, waypoints)."""

    name = "static"

    def setup(self, params: SimParams, start: FloatArray, seeds: NDArray[np.int64]) -> Setup:
        B, n = start.shape
        return TargetLaw.STATIC, np.zeros((B, 2 * n + 2)), np.zeros((B, 1, n))

    def spec(self) -> str:
        return self.name


@dataclass
class StaticTarget(TargetMotion):
    """The target stays where it starts."""

    name = "static"


@dataclass
class CircularTarget(TargetMotion):
    """Circle in the x-y plane through the start, about ``center`` (default the origin, units of rho0), at
    ``speed`` (default ``v_target_max``); ``clockwise`` flips the sense."""

    center_x: float = 0.0
    center_y: float = 0.0
    speed: float | None = None
    clockwise: bool = False
    name = "circle"

    def setup(self, params: SimParams, start: FloatArray, seeds: NDArray[np.int64]) -> Setup:
        B, n = start.shape
        c = np.zeros((B, n))
        c[:, 0] = self.center_x * params.rho0
        c[:, 1] = self.center_y * params.rho0
        rel = start - c
        R = np.hypot(rel[:, 0], rel[:, 1])
        v = params.v_target_max if self.speed is None else self.speed
        omega = np.where(R > 0, v / np.maximum(R, 1e-300), 0.0) * (-1.0 if self.clockwise else 1.0)
        tp = np.zeros((B, 2 * n + 2))
        tp[:, :n] = c
        if n == 3:
            tp[:, 2] = start[:, 2]
        tp[:, n] = R
        tp[:, 2 * n] = omega
        tp[:, 2 * n + 1] = np.arctan2(rel[:, 1], rel[:, 0])
        return TargetLaw.CIRCLE, tp, np.zeros((B, 1, n))


@dataclass
class OscillatingTarget(TargetMotion):
    """``x_T(t) = start + amplitude * axis * sin(omega t)`` with ``omega = speed / amplitude``."""

    amplitude: float = 0.2
    axis_x: float = 1.0
    axis_y: float = 0.0
    speed: float | None = None
    name = "oscillate"

    def setup(self, params: SimParams, start: FloatArray, seeds: NDArray[np.int64]) -> Setup:
        B, n = start.shape
        ax = np.zeros(n)
        ax[0], ax[1] = self.axis_x, self.axis_y
        nrm = np.linalg.norm(ax)
        if not nrm > 0:
            raise ValueError("oscillate: the axis must be nonzero")
        A = self.amplitude * params.rho0
        v = params.v_target_max if self.speed is None else self.speed
        tp = np.zeros((B, 2 * n + 2))
        tp[:, :n] = start
        tp[:, n : 2 * n] = A * ax / nrm
        tp[:, 2 * n] = v / A if A > 0 else 0.0
        return TargetLaw.OSCILLATE, tp, np.zeros((B, 1, n))


@dataclass
class WaypointTarget(TargetMotion):
    """Random waypoints (seeded per world) visited in turn at ``v_target_max``."""

    n_waypoints: int = 8
    name = "waypoints"

    def setup(self, params: SimParams, start: FloatArray, seeds: NDArray[np.int64]) -> Setup:
        B, n = start.shape
        K = int(self.n_waypoints)
        if K < 1:
            raise ValueError("waypoints: n_waypoints must be >= 1")
        g = rng.normal(seeds, 4242, (K, n))
        g /= np.linalg.norm(g, axis=-1, keepdims=True)
        rmax = params.rho0 - params.target_radius - 2 * params.separation
        r = rmax * rng.uniform(seeds, 4243, (K,)) ** (1.0 / n)
        return TargetLaw.WAYPOINTS, np.zeros((B, 2 * n + 2)), g * r[..., None]


for _name, _cls in (
    ("static", StaticTarget),
    ("circle", CircularTarget),
    ("oscillate", OscillatingTarget),
    ("waypoints", WaypointTarget),
):
    registry.register("motion", _name, _cls, source="navgame")


def make_target_motion(spec: str | TargetMotion) -> TargetMotion:
    """Build a target motion from a spec string such as ``"circle:speed=0.05"``."""
    if isinstance(spec, TargetMotion):
        return spec
    return registry.build("motion", spec)
