"""Range-sensor geometry computed inside the PPO robot's network from its plain observation.

A multilayer perceptron on raw relative positions has to learn ``|o_j - x| - rho_j`` and the direction away
from every obstacle before it can learn to keep clear of one; the navigation function's repulsion is sharp
exactly there, and cloning it from raw positions plateaus (action MSE ~0.08, the robot then collides with
random obstacles in ~20 % of episodes). :class:`GeometryFeatures` computes that geometry in the policy: for
each obstacle and for the workspace boundary, what a range sensor reports (clearance, its logarithm, the
unit direction away, the closing speed). It is a deterministic function of the observation the plain robot
already has: no navigation-function information, nothing the observation does not contain.

Input layout: :func:`navgame.sim.observations.robot_obs_layout` (own position, target relative, obstacles
relative ``(o_j - x) / rho0``, obstacle velocities over their cap, radii over rho0, ...).

Features appended to the observation, per obstacle ``j`` (with ``d_j = |o_j - x| / rho0``) and then for the
boundary (``d = 1 - |x| / rho0``, the direction away is ``-x / |x|``):

=====================  ====  ===================================================================
feature                size  meaning
=====================  ====  ===================================================================
clearance              1     ``c_j = d_j - rho_j / rho0`` (boundary: ``1 - |x| / rho0``)
log clearance          1     ``log(max(c_j, 1e-4))``: resolves the last few percent of rho0
direction away         n     ``-(o_j - x) / |o_j - x|`` (boundary: ``-x / |x|``)
closing speed          1     ``v_j . (x - o_j) / |x - o_j|`` in units of the obstacle cap (boundary: a
                             constant 0, kept so the shipped models' input size stays)
=====================  ====  ===================================================================

SB3 stores the extractor's class and arguments in the model's zip, so ``ppo:PATH`` runs such a model with no
further option.
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from navgame.sim.observations import robot_obs_layout

__all__ = ["GeometryFeatures", "geometry_dim"]

_EPS = 1e-6


def geometry_dim(m: int, n: int) -> int:
    """How many numbers :class:`GeometryFeatures` appends for ``m`` obstacles in ``n``-D."""
    return (m + 1) * (n + 3)


class GeometryFeatures(BaseFeaturesExtractor):
    """The observation followed by each obstacle's (and the boundary's) clearance, log clearance, unit
    direction away and closing speed; see the module docstring."""

    def __init__(self, observation_space: Any, m: int, n: int) -> None:
        d = int(observation_space.shape[0])
        layout = robot_obs_layout(m, n)
        expect = layout["time"].stop
        if d < expect:
            raise ValueError(
                f"GeometryFeatures(m={m}, n={n}) needs a robot observation of at least {expect} numbers, got {d}"
            )
        super().__init__(observation_space, d + geometry_dim(m, n))
        self.m, self.n = int(m), int(n)
        self.layout = layout

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        m, n, at = self.m, self.n, self.layout
        x = obs[:, at["position"]]
        rel = obs[:, at["obstacles"]].reshape(-1, m, n)  # (o_j - x) / rho0
        vel = obs[:, at["velocities"]].reshape(-1, m, n)
        rad = obs[:, at["radii"]]
        dist = torch.linalg.norm(rel, dim=-1)
        away = -rel / dist.clamp_min(_EPS).unsqueeze(-1)
        clear = dist - rad
        closing = (vel * away).sum(-1)  # the obstacle's velocity towards the robot
        rx = torch.linalg.norm(x, dim=-1, keepdim=True)
        b_clear = 1.0 - rx
        b_away = -x / rx.clamp_min(_EPS)
        feats = [
            clear,
            torch.log(clear.clamp_min(1e-4)),
            away.reshape(-1, m * n),
            closing,
            b_clear,
            torch.log(b_clear.clamp_min(1e-4)),
            b_away,
            torch.zeros_like(b_clear),
        ]
        return torch.cat([obs, *feats], dim=-1)
