"""Observations, normalized by the workspace scale so one policy transfers across scenario sizes.

Obstacle ``i``'s observation (ego-centric, positions divided by ``rho0``, velocities by the own speed cap):

=====================  ===========  ==========================================================
slice                  size         meaning
=====================  ===========  ==========================================================
own position           n            ``o_i / rho0``
robot                  n            ``(x - o_i) / rho0``
target                 n            ``(x_T - o_i) / rho0``
other obstacles        (m - 1) n    ``(o_j - o_i) / rho0`` for ``j = i+1, ..., i-1`` (cyclic)
robot velocity         n            ``x_dot / v_robot_max`` (the world's cap, see ``BatchSim.set_speed_caps``)
radii                  2            ``rho_i / rho0``, ``r_T / rho0``
speed ratio            1            ``1 / speed_ratio`` (``v_obstacle_max / v_robot_max``)
time                   1            ``t / (horizon dt)``
=====================  ===========  ==========================================================

The navigation function's information (:func:`navfn_features`, appended by learned robots trained with it):
``phi`` at the robot and the unit direction of ``-grad phi`` (``n + 1`` numbers, phi in ``[0, 1]``, the
direction in ``[-1, 1]``; zero where the gradient vanishes), on the world scaled to ``rho0 = 1`` as the
simulator's phi, for a given ``k``.

The robot's observation (for learned robots): own position, target and obstacles relative to it, target
velocity is not observed (as for the navigation function), the obstacles' last velocities over
``v_obstacle_max``, radii over ``rho0``, the clearance over ``rho0`` and the time fraction.

One robot for every obstacle count (:func:`pad_robot_observations`): the observation of ``m`` obstacles recast
as that of ``K`` slots, the nearest first (by clearance ``|o_j - x| - rho_j``); slots beyond ``m`` hold a
*phantom* (radius 0, at rest, ``2 rho0`` from the robot in the direction of the nearest wall, so outside the
workspace and farther than the wall), and with ``m > K`` the farthest obstacles are left out. The other
slots (own position, target, clearance, ratio, time, appended features) are unchanged.

Bounds (:func:`obstacle_obs_bounds`, :func:`robot_obs_bounds`; the PettingZoo env's observation spaces use
them). The workspace is the ball of radius ``rho0`` about the origin and the simulator keeps every state valid,
so each component provably lies in:

=====================================  ==================  ====================================================
component                              bounds              why
=====================================  ==================  ====================================================
absolute position (robot, obstacle)    ``[-1, 1]``         the robot never crosses the boundary (a substep
                                                           covers at most half its free path to it; contact
                                                           is a collision and freezes the world); obstacles
                                                           and the target stay inside (kept valid)
relative position (robot, target,      ``[-2, 2]``         difference of two points of the ball
obstacles)
velocity over its cap                  ``[-1, 1]``         commands are norm-clipped to the cap; the robot's
                                                           velocity is its displacement over ``dt`` (at most
                                                           ``v_robot_max dt``)
radii over ``rho0``                    ``[0, 1]``          ``0 < r < rho0``
clearance over ``rho0``                ``[-1, 1]``         ``<= rho0 - |x| <= rho0``; ``>= -max rho_j`` (inside
                                                           an obstacle at a collision's last substep)
speed ratio ``v_o / v_r``              ``[0, max(1, R)]``  ``R``: the largest ``v_obstacle_max / v_robot_max``
                                                           the env will use (default: its params')
time fraction                          ``[0, 1]``          ``t <= horizon dt`` (the episode ends at the horizon)
=====================================  ==================  ====================================================

Rounding stays far below float32's resolution at 1, so the bounds hold for the float32 values
(``tests/test_env.py`` fuzzes them with extreme actions).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from navgame.core.navfn import evaluate_batch
from navgame.sim import BatchSim, SimParams

__all__ = [
    "obstacle_obs_dim",
    "obstacle_observations",
    "robot_obs_dim",
    "robot_obs_layout",
    "robot_observations",
    "pad_robot_observations",
    "navfn_feature_dim",
    "navfn_features",
    "observations_into",
    "obstacle_obs_bounds",
    "robot_obs_bounds",
    "state_bounds",
]

FloatArray = NDArray[np.float32]


def obstacle_obs_dim(params: SimParams) -> int:
    """Length of one obstacle's observation vector."""
    n, m = params.n, params.m
    return 4 * n + (m - 1) * n + 4


def robot_obs_layout(m: int, n: int) -> dict[str, slice]:
    """Where each part of the robot's observation sits (``m`` obstacles in ``n``-D; the table in the module
    docstring): ``position``, ``target``, ``obstacles`` (``(o_j - x) / rho0``, m n), ``velocities`` (m n),
    ``radii`` (m), ``target_radius``, ``clearance``, ``ratio``, ``time``."""
    sizes = [("position", n), ("target", n), ("obstacles", m * n), ("velocities", m * n), ("radii", m)]
    sizes += [("target_radius", 1), ("clearance", 1), ("ratio", 1), ("time", 1)]
    out, at = {}, 0
    for name, size in sizes:
        out[name] = slice(at, at + size)
        at += size
    return out


def robot_obs_dim(params: SimParams, nf_k: float | None = None, slots: int | None = None) -> int:
    """Length of the robot's observation vector (with ``nf_k``: and its :func:`navfn_features`; with
    ``slots``: recast for that many obstacle slots, :func:`pad_robot_observations`)."""
    end = robot_obs_layout(params.m if slots is None else int(slots), params.n)["time"].stop
    return end + (0 if nf_k is None else navfn_feature_dim(params))


def _ratio_high(params: SimParams, inverse_ratio_max: float | None) -> float:
    r = params.v_obstacle_max / params.v_robot_max if inverse_ratio_max is None else float(inverse_ratio_max)
    return max(1.0, r)


def obstacle_obs_bounds(
    params: SimParams, inverse_ratio_max: float | None = None
) -> tuple[FloatArray, FloatArray]:
    """``(low, high)`` float32 arrays that bound every obstacle observation (see the module docstring);
    ``inverse_ratio_max``: the largest ``v_obstacle_max / v_robot_max`` of any world (default: the params')."""
    n, m = params.n, params.m
    rel = 2 * n + (m - 1) * n  # robot, target and the other obstacles, relative to the own position
    lo = np.concatenate([np.full(n, -1.0), np.full(rel, -2.0), np.full(n, -1.0), np.zeros(4)])
    hi = np.concatenate(
        [
            np.full(n, 1.0),
            np.full(rel, 2.0),
            np.full(n, 1.0),
            [1.0, 1.0, _ratio_high(params, inverse_ratio_max), 1.0],
        ]
    )
    return lo.astype(np.float32), hi.astype(np.float32)


def robot_obs_bounds(
    params: SimParams, inverse_ratio_max: float | None = None
) -> tuple[FloatArray, FloatArray]:
    """``(low, high)`` float32 arrays that bound every robot observation (see the module docstring)."""
    n, m = params.n, params.m
    top = _ratio_high(params, inverse_ratio_max)
    lo = np.concatenate(
        [np.full(n, -1.0), np.full(n + m * n, -2.0), np.full(m * n, -1.0), np.zeros(m + 1), [-1.0, 0.0, 0.0]]
    )
    hi = np.concatenate(
        [np.full(n, 1.0), np.full(n + m * n, 2.0), np.full(m * n, 1.0), np.ones(m + 1), [1.0, top, 1.0]]
    )
    return lo.astype(np.float32), hi.astype(np.float32)


def state_bounds(params: SimParams) -> tuple[FloatArray, FloatArray]:
    """``(low, high)`` of the PettingZoo env's global ``state()``: positions over rho0 in [-1, 1], the robot's
    velocity over its cap in [-1, 1], the time fraction in [0, 1]."""
    n, m = params.n, params.m
    d = 2 * n + m * n + n
    return np.concatenate([np.full(d, -1.0), [0.0]]).astype(np.float32), np.ones(d + 1, np.float32)


@numba.njit(cache=True)
def _observe(x_, obst_, target_, rvel_, ovel_, t_, orad, c, vo_, vr_, out_o, out_r, want_o, want_r):
    """Observations of every world: obstacles into ``out_o`` (B, m, d_o), the robot into ``out_r`` (B, d_r).

    ``c`` = (rho0, r_T, horizon * dt); ``vo_``, ``vr_``: the worlds' speed caps (B,).
    """
    B, m, n = obst_.shape
    r0, r_t, T = c[0], c[1], c[2]
    for b in range(B):
        v_o = vo_[b]
        v_r = vr_[b]
        ratio = v_o / v_r
        x, obst, target, rvel, ovel = x_[b], obst_[b], target_[b], rvel_[b], ovel_[b]
        tf = t_[b] / T
        if want_o:
            oo = out_o[b]
            for i in range(m):
                for a in range(n):
                    oo[i, a] = obst[i, a] / r0
                    oo[i, n + a] = (x[a] - obst[i, a]) / r0
                    oo[i, 2 * n + a] = (target[a] - obst[i, a]) / r0
                col = 3 * n
                for q in range(1, m):
                    j = (i + q) % m
                    for a in range(n):
                        oo[i, col + a] = (obst[j, a] - obst[i, a]) / r0
                    col += n
                for a in range(n):
                    oo[i, col + a] = rvel[a] / v_r
                col += n
                oo[i, col] = orad[i] / r0
                oo[i, col + 1] = r_t / r0
                oo[i, col + 2] = ratio
                oo[i, col + 3] = tf
        if want_r:
            orr = out_r[b]
            s = 0.0
            for a in range(n):
                s += x[a] * x[a]
            clear = r0 - math.sqrt(s)
            for j in range(m):
                s = 0.0
                for a in range(n):
                    d = obst[j, a] - x[a]
                    s += d * d
                cj = math.sqrt(s) - orad[j]
                if cj < clear:
                    clear = cj
            vdiv = max(v_o, 1e-12)
            for a in range(n):
                orr[a] = x[a] / r0
                orr[n + a] = (target[a] - x[a]) / r0
            col = 2 * n
            for j in range(m):
                for a in range(n):
                    orr[col + a] = (obst[j, a] - x[a]) / r0
                col += n
            for j in range(m):
                for a in range(n):
                    orr[col + a] = ovel[j, a] / vdiv
                col += n
            for j in range(m):
                orr[col + j] = orad[j] / r0
            col += m
            orr[col] = r_t / r0
            orr[col + 1] = clear / r0
            orr[col + 2] = ratio
            orr[col + 3] = tf


def observations_into(
    sim: BatchSim,
    out_obstacles: FloatArray | None = None,
    out_robot: FloatArray | None = None,
    obstacle_velocity: NDArray[np.float64] | None = None,
) -> None:
    """Write the obstacles' (B, m, d_o) and/or the robot's (B, d_r) observations into the given float32 arrays;
    ``obstacle_velocity`` (B, m, n): what the robot observes of the obstacles' velocities instead of
    ``sim.state.obstacle_velocity``."""
    p = sim.params
    s = sim.state
    c = np.array([p.rho0, p.target_radius, p.horizon * p.dt])
    want_o = out_obstacles is not None
    want_r = out_robot is not None
    oo = out_obstacles if want_o else np.empty((1, 1, 1), np.float32)
    orr = out_robot if want_r else np.empty((1, 1), np.float32)
    _observe(
        s.robot,
        s.obstacles,
        s.target,
        s.robot_velocity,
        s.obstacle_velocity if obstacle_velocity is None else obstacle_velocity,
        s.t,
        sim.obstacle_radii,
        c,
        sim.v_obstacle_max,
        sim.v_robot_max,
        oo,
        orr,
        want_o,
        want_r,
    )


def obstacle_observations(sim: BatchSim) -> FloatArray:
    """Observations of every obstacle of every world, shape (B, m, obs_dim), float32."""
    s = sim.state
    out = np.empty(s.obstacles.shape[:2] + (obstacle_obs_dim(sim.params),), np.float32)
    observations_into(sim, out_obstacles=out)
    return out


def robot_observations(
    sim: BatchSim,
    nf_k: float | None = None,
    slots: int | None = None,
    obstacle_velocity: NDArray[np.float64] | None = None,
) -> FloatArray:
    """The robot's observation in every world, shape (B, obs_dim), float32; with ``nf_k`` followed by
    :func:`navfn_features` at that k (learned robots trained with them); with ``slots`` recast for that many
    obstacle slots, nearest first (:func:`pad_robot_observations`: one robot for every obstacle count).
    ``obstacle_velocity``: the obstacles' velocities to observe (default ``sim.state.obstacle_velocity``)."""
    s = sim.state
    out = np.empty((s.robot.shape[0], robot_obs_dim(sim.params)), np.float32)
    observations_into(sim, out_robot=out, obstacle_velocity=obstacle_velocity)
    if nf_k is not None:
        out = np.concatenate([out, navfn_features(sim, nf_k)], axis=1)
    if slots is None:
        return out
    return pad_robot_observations(out, sim.params.m, sim.params.n, int(slots))


PHANTOM_DISTANCE = 2.0
"""How far (over rho0) from the robot :func:`pad_robot_observations` puts a phantom: beyond the wall, since the
robot is inside the unit ball."""


def pad_robot_observations(obs: NDArray[np.float32], m: int, n: int, slots: int) -> NDArray[np.float32]:
    """Robot observations (B, d) of ``m`` obstacles in ``n``-D recast for ``slots`` obstacle slots, nearest
    first, phantoms in the empty slots (the module docstring); numbers after the layout's ``time`` slot
    (appended features) are kept. ``m == slots`` still sorts."""
    obs = np.asarray(obs, np.float32)
    if obs.ndim != 2:
        raise ValueError(f"robot observations must be (B, d), got shape {obs.shape}")
    src = robot_obs_layout(m, n)
    if obs.shape[1] < src["time"].stop:
        raise ValueError(
            f"a robot observation of {m} obstacles in {n}-D has >= {src['time'].stop} numbers, got {obs.shape[1]}"
        )
    if slots < 1:
        raise ValueError(f"slots must be >= 1, got {slots}")
    B = obs.shape[0]
    rel = obs[:, src["obstacles"]].reshape(B, m, n)
    vel = obs[:, src["velocities"]].reshape(B, m, n)
    rad = obs[:, src["radii"]]
    order = np.argsort(np.linalg.norm(rel, axis=-1) - rad, axis=1, kind="stable")[:, :slots]
    keep = min(m, slots)
    out_rel = np.zeros((B, slots, n), np.float32)
    out_vel = np.zeros((B, slots, n), np.float32)
    out_rad = np.zeros((B, slots), np.float32)
    out_rel[:, :keep] = np.take_along_axis(rel, order[:, :, None], axis=1)
    out_vel[:, :keep] = np.take_along_axis(vel, order[:, :, None], axis=1)
    out_rad[:, :keep] = np.take_along_axis(rad, order, axis=1)
    if keep < slots:
        x = obs[:, src["position"]].astype(np.float64)
        r = np.linalg.norm(x, axis=1, keepdims=True)
        wall = np.where(r > 1e-9, x / np.maximum(r, 1e-300), np.eye(n)[0])
        out_rel[:, keep:] = (PHANTOM_DISTANCE * wall)[:, None, :].astype(np.float32)
    dst = robot_obs_layout(slots, n)
    out = np.empty((B, dst["time"].stop + obs.shape[1] - src["time"].stop), np.float32)
    out[:, : 2 * n] = obs[:, : 2 * n]
    out[:, dst["obstacles"]] = out_rel.reshape(B, slots * n)
    out[:, dst["velocities"]] = out_vel.reshape(B, slots * n)
    out[:, dst["radii"]] = out_rad
    out[:, dst["target_radius"].start :] = obs[:, src["target_radius"].start :]
    return out


def navfn_feature_dim(params: SimParams) -> int:
    """Length of :func:`navfn_features`' rows: phi and the direction of ``-grad phi``."""
    return params.n + 1


def navfn_features(sim: BatchSim, k: float) -> FloatArray:
    """``[phi, -grad phi / |grad phi|]`` at the robot in every world, (B, n + 1) float32 (module docstring)."""
    s = sim.state
    p = sim.params
    inv = 1.0 / p.rho0
    ev = evaluate_batch(
        1.0,
        s.obstacles * inv,
        np.asarray(sim.obstacle_radii, np.float64) * inv,
        s.target * inv,
        p.target_radius * inv,
        s.robot * inv,
        float(k),
    )
    out = np.empty((s.robot.shape[0], p.n + 1), np.float32)
    out[:, 0] = np.nan_to_num(ev.phi, nan=1.0)
    out[:, 1:] = -np.nan_to_num(ev.direction)
    return out
