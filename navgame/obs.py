"""Observations, normalized by the workspace scale so one policy transfers across scenario sizes.

Obstacle ``i``'s observation (ego-centric, positions divided by ``rho0``, velocities by the own speed cap):

=====================  ===========  ==========================================================
slice                  size         meaning
=====================  ===========  ==========================================================
own position           n            ``o_i / rho0``
robot                  n            ``(x - o_i) / rho0``
target                 n            ``(x_T - o_i) / rho0``
other obstacles        (m - 1) n    ``(o_j - o_i) / rho0`` for ``j = i+1, ..., i-1`` (cyclic)
robot velocity         n            ``x_dot / v_robot_max``
radii                  2            ``rho_i / rho0``, ``r_T / rho0``
speed ratio            1            ``1 / speed_ratio`` (``v_obstacle_max / v_robot_max``)
time                   1            ``t / (horizon dt)``
=====================  ===========  ==========================================================

The robot's observation (for learned robots): own position, target and obstacles relative to it, target
velocity is not observed (as for the navigation function), the obstacles' last velocities over
``v_obstacle_max``, radii over ``rho0``, the clearance over ``rho0`` and the time fraction.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from navgame.sim import BatchSim, SimParams

__all__ = ["obstacle_obs_dim", "obstacle_observations", "robot_obs_dim", "robot_observations"]

FloatArray = NDArray[np.float32]


def obstacle_obs_dim(params: SimParams) -> int:
    """Length of one obstacle's observation vector."""
    n, m = params.n, params.m
    return 4 * n + (m - 1) * n + 4


def obstacle_observations(sim: BatchSim) -> FloatArray:
    """Observations of every obstacle of every world, shape (B, m, obs_dim), float32."""
    p = sim.params
    s = sim._require()
    B, m, n = s.obstacles.shape
    r0 = p.rho0
    o = s.obstacles
    parts = [
        o / r0,
        (s.robot[:, None, :] - o) / r0,
        (s.target[:, None, :] - o) / r0,
    ]
    if m > 1:
        idx = (np.arange(m)[:, None] + np.arange(1, m)[None, :]) % m  # (m, m-1)
        others = (o[:, idx, :] - o[:, :, None, :]) / r0  # (B, m, m-1, n)
        parts.append(others.reshape(B, m, (m - 1) * n))
    parts.append(np.broadcast_to((s.robot_velocity / p.v_robot_max)[:, None, :], (B, m, n)))
    radii = np.empty((B, m, 2))
    radii[:, :, 0] = np.asarray(p.obstacle_radii) / r0
    radii[:, :, 1] = p.target_radius / r0
    parts.append(radii)
    extra = np.empty((B, m, 2))
    extra[:, :, 0] = p.v_obstacle_max / p.v_robot_max
    extra[:, :, 1] = (s.t / (p.horizon * p.dt))[:, None]
    parts.append(extra)
    return np.concatenate(parts, axis=-1).astype(np.float32)


def robot_obs_dim(params: SimParams) -> int:
    """Length of the robot's observation vector."""
    n, m = params.n, params.m
    return 2 * n + 2 * m * n + m + 1 + 2 + 1


def robot_observations(sim: BatchSim) -> FloatArray:
    """The robot's observation in every world, shape (B, obs_dim), float32."""
    p = sim.params
    s = sim._require()
    B, m, n = s.obstacles.shape
    r0 = p.rho0
    rel_o = (s.obstacles - s.robot[:, None, :]) / r0
    vo = s.obstacle_velocity / max(p.v_obstacle_max, 1e-12)
    orad = np.asarray(p.obstacle_radii)
    clear = np.minimum(
        r0 - np.linalg.norm(s.robot, axis=-1),
        (np.linalg.norm(s.obstacles - s.robot[:, None, :], axis=-1) - orad).min(axis=-1, initial=np.inf),
    )
    parts = [
        s.robot / r0,
        (s.target - s.robot) / r0,
        rel_o.reshape(B, m * n),
        vo.reshape(B, m * n),
        np.broadcast_to(orad / r0, (B, m)),
        np.full((B, 1), p.target_radius / r0),
        (clear / r0)[:, None],
        np.full((B, 1), p.v_obstacle_max / p.v_robot_max),
        (s.t / (p.horizon * p.dt))[:, None],
    ]
    return np.concatenate(parts, axis=-1).astype(np.float32)
