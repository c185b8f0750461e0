"""Obstacle policies: scripted (static, oscillating, circling, random, swarming, blocking) and learned.

Every adversary is built from a spec string with options, e.g. ``"swarm:nu1=3,nu2=9"``; unknown options are
an error. An adversary maps the simulator's state to obstacle velocities (B, m, n) in world units; the
simulator clips them to each world's speed cap (``sim.v_obstacle_max``, (B,): scripted adversaries scale by it,
so one batch may hold several speed ratios) and keeps the obstacles valid. Lengths in options are in units of
``rho0``.

==============  ===========================================================================================
name            behaviour
==============  ===========================================================================================
``static``      obstacles stay put
``oscillate``   back and forth along ``axis`` with a common frequency, neighbours in antiphase (Fig. 3)
``circle``      each obstacle circles the origin at full speed
``random``      a random heading at full speed, redrawn every ``hold`` steps (seeded per world)
``swarm``       negated gradient of ``sum_j V(d_ij)``, ``V(d) = 1/(nu1 d)^2 + log^2(nu2 d)`` over the fully
                connected network of obstacles, target and robot (Figs. 4-5), ``d`` in units of rho0
``blocker``     each obstacle heads for a slot on the robot-target segment just in front of the robot
==============  ===========================================================================================

Learned adversaries (``ppo:PATH``) live in :mod:`navgame.policies.learned`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TypeVar

import numba
import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.core import rng
from navgame.sim import BatchSim

__all__ = [
    "Adversary",
    "StaticAdversary",
    "OscillatingAdversary",
    "CirclingAdversary",
    "RandomAdversary",
    "SwarmAdversary",
    "BlockerAdversary",
    "track",
    "clip_norm",
    "command_over_cap",
    "forecast_copy",
    "set_rows",
]

FloatArray = NDArray[np.float64]


class Adversary:
    """Base class for obstacle policies."""

    name = "adversary"

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:  # noqa: B027 - optional hook
        """Called after the worlds ``mask`` ((B,) bool; None: every world, a new batch) started an episode
        (remember start positions, forget plans, ...): reset only those rows of any per-world state
        (:func:`set_rows`), so that a VecEnv's running worlds keep theirs."""

    def act(self, sim: BatchSim) -> FloatArray:
        """Obstacle velocities (B, m, n) in world units per time."""
        raise NotImplementedError

    def act_in(self, sim: BatchSim, worlds: NDArray[np.bool_]) -> FloatArray:
        """Obstacle velocities (B, m, n) of which only the rows ``worlds`` (B,) will be used (a portfolio
        playing this strategy in some of its worlds): a strategy that plans per world may skip the others.
        Default: :meth:`act`."""
        return self.act(sim)

    def spec(self) -> str:
        """The string that rebuilds this adversary."""
        return self.name


_T = TypeVar("_T")


_A = TypeVar("_A", bound=np.ndarray)


def set_rows(cur: np.ndarray | None, fresh: _A, mask: NDArray[np.bool_] | None) -> _A:
    """A policy's per-world reset of one batch-first array: ``cur`` with the rows ``mask`` of ``fresh``
    (in place); ``fresh`` itself where ``mask`` is None or ``cur`` is missing or of another shape (a new
    batch). ``self._plan = set_rows(self._plan, np.zeros(shape), mask)``."""
    if mask is None or cur is None or cur.shape != fresh.shape:
        return fresh
    cur[mask] = fresh[mask]
    return cur  # type: ignore[return-value]


def forecast_copy(name: str, sim: BatchSim, game: _T) -> _T:
    """``copy.deepcopy(game)`` (the simulator ``sim``, or a tuple holding it and a strategy) for an exact
    forecast of the game; a one-line ValueError from adversary ``name`` when the robot's controller cannot be
    copied (ORCA's RVO2 simulators)."""
    try:
        return copy.deepcopy(game)
    except TypeError as exc:
        ctrl = sim.controller
        who = spec() if callable(spec := getattr(ctrl, "spec", None)) else ctrl.name
        raise ValueError(
            f"{name}: the robot's controller {who!r} cannot be copied for the forecasts ({exc}); play a "
            "strategy that needs no forecast against it"
        ) from None


def track(sim: BatchSim, ref: FloatArray) -> FloatArray:
    """Velocity that reaches ``ref`` in one step, capped at the speed limit by the simulator."""
    s = sim.state
    return (ref - s.obstacles) / sim.params.dt


def clip_norm(v: FloatArray, cap: FloatArray) -> FloatArray:
    """``v`` (B, m, n) with each row's norm capped at ``cap`` (broadcast to (B, m, 1)), with the simulator's
    arithmetic (:func:`navgame.sim.kernel.clip_rows`)."""
    sp = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    f = np.where(sp > cap, cap / np.where(sp > 0, sp, 1.0), 1.0)
    return v * f


def command_over_cap(sim: BatchSim, vel: FloatArray) -> FloatArray:
    """The command the simulator executes for velocities ``vel`` (B, m, n), over each world's obstacle speed
    cap: ``clip_norm(vel, cap) / cap``, in the unit ball. A policy's action target when it imitates a
    strategy: a one-step tracking velocity far from its reference is many caps long, and clipping its
    components to [-1, 1] instead would turn its direction towards a diagonal."""
    cap = sim.v_obstacle_max[:, None, None]
    return clip_norm(np.asarray(vel, np.float64), cap) / np.maximum(cap, 1e-300)


@dataclass
class StaticAdversary(Adversary):
    """Obstacles stay where they start."""

    name = "static"

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        return np.zeros_like(s.obstacles)


@dataclass
class OscillatingAdversary(Adversary):
    """``o_j(t) = o_j(0) + A sin(omega t + j pi) axis`` with ``omega = speed * v_max / A`` (Fig. 3)."""

    amplitude: float = 0.2
    axis_x: float = 1.0
    axis_y: float = 0.0
    speed: float = 1.0
    name = "oscillate"

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        self._start = set_rows(getattr(self, "_start", None), sim.state.obstacles.copy(), mask)

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        p = sim.params
        ax = np.zeros(p.n)
        ax[0], ax[1] = self.axis_x, self.axis_y
        ax /= np.linalg.norm(ax)
        A = self.amplitude * p.rho0
        omega = (self.speed * sim.v_obstacle_max / A)[:, None]  # per world: its own speed cap
        phase = np.pi * np.arange(p.m)
        t1 = (s.t + p.dt)[:, None]
        ref = self._start + (A * np.sin(omega * t1 + phase))[..., None] * ax
        return track(sim, ref)


@dataclass
class CirclingAdversary(Adversary):
    """Each obstacle circles the origin at ``speed * v_max``, alternate obstacles in opposite senses; the
    first ``n_static`` obstacles stay put (the Sphero lab has one static, one circling obstacle)."""

    speed: float = 1.0
    n_static: int = 0
    name = "circle"

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        p = sim.params
        o = s.obstacles
        tang = np.zeros_like(o)
        tang[..., 0], tang[..., 1] = -o[..., 1], o[..., 0]
        nrm = np.linalg.norm(tang, axis=-1, keepdims=True)
        sense = np.where(np.arange(p.m) % 2 == 0, 1.0, -1.0)
        sense[: int(self.n_static)] = 0.0
        vmax = sim.v_obstacle_max[:, None, None]
        return sense[None, :, None] * self.speed * vmax * tang / np.maximum(nrm, 1e-300)


@dataclass
class RandomAdversary(Adversary):
    """A random heading at full speed per obstacle, redrawn every ``hold`` steps, seeded per world."""

    hold: int = 20
    name = "random"

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        p = sim.params
        # one draw per (world, block of `hold` steps), keyed by the world's seed: batch-independent
        block = s.steps // max(int(self.hold), 1)
        g = rng.normal(s.seeds * 100_003 + block, 9000, (p.m, p.n))
        g /= np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-300)
        return sim.v_obstacle_max[:, None, None] * g


@numba.njit(cache=True)
def _swarm_force(obst, robot, target, rho0, nu1, nu2, w_robot, w_target, out):
    """``out[b, i] = -sum_j w_j V'(d_ij) (o_i - p_j) / d_ij`` over the other obstacles, robot and target, with
    positions over rho0 and ``V'(d) = -2 / (nu1^2 d^3) + 2 log(nu2 d) / d`` (d floored at 1e-9)."""
    B, m, n = obst.shape
    inv = 1.0 / rho0
    for b in range(B):
        for i in range(m):
            for a in range(n):
                out[b, i, a] = 0.0
            for j in range(m + 2):
                if j == i:
                    continue
                w = 1.0 if j < m else (w_robot if j == m else w_target)
                d2 = 0.0
                for a in range(n):
                    q = robot[b, a] if j == m else (target[b, a] if j == m + 1 else obst[b, j, a])
                    diff = (obst[b, i, a] - q) * inv
                    d2 += diff * diff
                d = max(math.sqrt(d2), 1e-9)
                dv = -2.0 / (nu1 * nu1 * d * d * d) + 2.0 * math.log(nu2 * d) / d
                c = w * dv / d
                for a in range(n):
                    q = robot[b, a] if j == m else (target[b, a] if j == m + 1 else obst[b, j, a])
                    out[b, i, a] -= c * (obst[b, i, a] - q) * inv


@dataclass
class SwarmAdversary(Adversary):
    """Swarming cohesion and separation (Figs. 4-5, refs [52, 53] of the paper).

    Obstacle ``i`` follows ``-gain * v_max * grad_i sum_j w_j V(d_ij / rho0)``, ``V(d) = 1/(nu1 d)^2 +
    log^2(nu2 d)``, over the other obstacles (weight 1), the target (``w_target``) and the robot
    (``w_robot``); target and robot ignore it. ``V`` has its minimum where ``nu2 d`` solves
    ``log(nu2 d) (nu2 d)^2 = (nu2 / nu1)^2``.
    """

    nu1: float = 3.0
    nu2: float = 2.5
    gain: float = 1.0
    w_robot: float = 1.0
    w_target: float = 1.0
    name = "swarm"

    def __post_init__(self) -> None:
        if not (self.nu1 > 0 and self.nu2 > 0 and self.gain > 0):
            raise ValueError("swarm needs nu1 > 0, nu2 > 0, gain > 0")

    def force(self, sim: BatchSim) -> FloatArray:
        """``-grad sum_j w_j V`` per obstacle, in normalized units (B, m, n)."""
        s = sim.state
        out = np.empty_like(s.obstacles)
        _swarm_force(
            s.obstacles,
            s.robot,
            s.target,
            sim.params.rho0,
            self.nu1,
            self.nu2,
            self.w_robot,
            self.w_target,
            out,
        )
        return out

    def act(self, sim: BatchSim) -> FloatArray:
        return (self.gain * sim.v_obstacle_max)[:, None, None] * self.force(sim)


@dataclass
class BlockerAdversary(Adversary):
    """Obstacles head for slots just in front of the robot on its segment to the target.

    Slot ``j`` sits ``standoff`` (units of rho0, beyond the obstacle's radius) from the robot towards the
    target, spread sideways by ``spread`` radii so several obstacles form a wall.
    """

    standoff: float = 0.05
    spread: float = 2.1
    name = "blocker"

    def act(self, sim: BatchSim) -> FloatArray:
        s = sim.state
        p = sim.params
        orad = np.asarray(p.obstacle_radii)
        d = s.target - s.robot
        u = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
        perp = np.zeros_like(u)
        perp[:, 0], perp[:, 1] = -u[:, 1], u[:, 0]
        off = (np.arange(p.m) - (p.m - 1) / 2.0) * self.spread * orad.mean()
        ahead = (orad + self.standoff * p.rho0)[None, :, None] * u[:, None, :]
        ref = s.robot[:, None, :] + ahead + off[None, :, None] * perp[:, None, :]
        return track(sim, ref)


for _name, _cls in (
    ("static", StaticAdversary),
    ("oscillate", OscillatingAdversary),
    ("circle", CirclingAdversary),
    ("random", RandomAdversary),
    ("swarm", SwarmAdversary),
    ("blocker", BlockerAdversary),
):
    registry.register("adversary", _name, _cls, source="navgame")
