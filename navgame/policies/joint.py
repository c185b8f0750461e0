"""The joint adversary: one policy that sees the whole world and moves every obstacle at once.

A shared ego-centric policy (:class:`navgame.policies.learned.PolicyAdversary`) gives each obstacle the same
map from its own view to its own velocity, so it cannot play a *role* in a formation (the cage's left wall, the
trap's lure). The joint policy observes the world as a set: a global part (robot, target, the speed ratio, the
time) and one *token* per obstacle, and outputs one velocity per token. Its network
(:mod:`navgame.policies.joint_net`) is equivariant to relabelling the obstacles: it treats the tokens as a set
(self-attention without positions), so permuting the obstacles permutes their velocities and nothing else, and
one network plays any obstacle count up to its number of ``slots`` (absent slots are masked out).

Observation (:func:`joint_observations`, float32, positions over ``rho0``, velocities over their caps):

=====================  ===========  ==========================================================
slice                  size         meaning
=====================  ===========  ==========================================================
robot                  n            ``x / rho0``
target                 n            ``x_T / rho0``
target - robot         n            ``(x_T - x) / rho0``
robot velocity         n            ``x_dot / v_robot_max``
target radius          1            ``r_T / rho0``
speed ratio            1            ``v_obstacle_max / v_robot_max`` (``1 / ratio``)
time                   1            ``t / (horizon dt)``
obstacle count         1            ``m / slots``
then per slot ``i``:
obstacle               n            ``o_i / rho0``
obstacle - robot       n            ``(o_i - x) / rho0``
obstacle - target      n            ``(o_i - x_T) / rho0``
obstacle velocity      n            last velocity over ``v_obstacle_max``
radius                 1            ``rho_i / rho0``
present                1            1 for ``i < m``, 0 for an empty slot (whose other numbers are 0)
=====================  ===========  ==========================================================

The action is ``slots * n`` numbers in ``[-1, 1]``, slot ``i``'s ``n`` the velocity of obstacle ``i`` over
the world's ``v_obstacle_max``; empty slots' actions are ignored.

A joint model is self-describing: its zip stores ``{"slots": S, "n": n}`` as the model attribute
``navgame_joint`` (:data:`JOINT_ATTR`), so ``ppo:PATH`` plays it as a :class:`JointAdversary` with nothing else
given (:func:`navgame.policies.learned.load_ppo_adversary`). It needs no forecast, so it plays wherever an
adversary spec goes, the RL robot's training env (:class:`navgame.envs.vec.RobotVecEnv`) included.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.policies.adversaries import Adversary
from navgame.policies.inference import mean_actions
from navgame.sim import BatchSim

__all__ = ["JOINT_ATTR", "JointAdversary", "joint_layout", "joint_obs_dim", "joint_observations", "joint_of"]

JOINT_ATTR = "navgame_joint"
"""The model attribute that makes an SB3 model a joint adversary: ``{"slots": S, "n": n}``."""


def joint_layout(n: int) -> tuple[int, int]:
    """(global size, token size) of the joint observation in ``n`` dimensions."""
    return 4 * n + 4, 4 * n + 2


def joint_obs_dim(n: int, slots: int) -> int:
    """Length of the joint observation: the global part and ``slots`` tokens."""
    g, t = joint_layout(n)
    return g + slots * t


def joint_of(model: Any) -> dict[str, int] | None:
    """The model's joint layout ``{"slots": S, "n": n}``, or None for a model that is not a joint adversary."""
    meta = getattr(model, JOINT_ATTR, None)
    if not isinstance(meta, dict):
        return None
    return {"slots": int(meta["slots"]), "n": int(meta["n"])}


def joint_observations(sim: BatchSim, slots: int) -> NDArray[np.float32]:
    """The joint observation (B, :func:`joint_obs_dim`) of every world (module docstring)."""
    p = sim.params
    s = sim.state
    B, m, n = s.obstacles.shape
    if m > slots:
        raise ValueError(
            f"the joint adversary has {slots} obstacle slots, this scenario has {m} obstacles; use a scenario "
            f"with at most {slots} obstacles or a model trained with more slots"
        )
    r0 = p.rho0
    g, t = joint_layout(n)
    out = np.zeros((B, g + slots * t), np.float64)
    vo = sim.v_obstacle_max
    vr = sim.v_robot_max
    out[:, 0:n] = s.robot / r0
    out[:, n : 2 * n] = s.target / r0
    out[:, 2 * n : 3 * n] = (s.target - s.robot) / r0
    out[:, 3 * n : 4 * n] = s.robot_velocity / vr[:, None]
    out[:, 4 * n] = p.target_radius / r0
    out[:, 4 * n + 1] = vo / vr
    out[:, 4 * n + 2] = s.t / (p.horizon * p.dt)
    out[:, 4 * n + 3] = m / slots
    tok = out[:, g:].reshape(B, slots, t)
    o = s.obstacles
    tok[:, :m, 0:n] = o / r0
    tok[:, :m, n : 2 * n] = (o - s.robot[:, None]) / r0
    tok[:, :m, 2 * n : 3 * n] = (o - s.target[:, None]) / r0
    tok[:, :m, 3 * n : 4 * n] = s.obstacle_velocity / vo[:, None, None]
    tok[:, :m, 4 * n] = np.asarray(p.obstacle_radii) / r0
    tok[:, :m, 4 * n + 1] = 1.0
    return out.astype(np.float32)


class JointAdversary(Adversary):
    """Plays a joint model (module docstring): one call of the network per step for the whole batch.

    ``policy`` is an SB3 model with a :data:`JOINT_ATTR` attribute, or a callable mapping joint observations
    (B, d) to actions (B, slots * n); give ``slots`` and ``n`` with a callable."""

    def __init__(
        self,
        policy: Any,
        name: str = "joint",
        deterministic: bool = True,
        slots: int | None = None,
        n: int | None = None,
    ) -> None:
        meta = joint_of(policy)
        if meta is None and (slots is None or n is None):
            raise ValueError(
                f"adversary {name!r}: not a joint model (no {JOINT_ATTR!r} attribute); give slots and n for a "
                "callable policy"
            )
        self.slots = int(slots if slots is not None else meta["slots"])  # type: ignore[index]
        self.n = int(n if n is not None else meta["n"])  # type: ignore[index]
        self.policy = policy
        self.name = name
        self._actions = mean_actions(policy, deterministic) if hasattr(policy, "predict") else None

    def reset(self, sim: BatchSim) -> None:
        """Check at the episode's start that the model fits the scenario (dimension and obstacle count)."""
        self._check(sim)

    def _check(self, sim: BatchSim) -> None:
        p = sim.params
        if p.n != self.n:
            raise ValueError(
                f"adversary {self.name!r} was trained in {self.n}-D, this scenario is {p.n}-D; use a joint model "
                f"trained in {p.n}-D"
            )
        if p.m > self.slots:
            raise ValueError(
                f"adversary {self.name!r} has {self.slots} obstacle slots, this scenario has {p.m} obstacles; "
                f"use a scenario with at most {self.slots} obstacles"
            )

    def act(self, sim: BatchSim) -> NDArray[np.float64]:
        self._check(sim)
        obs = joint_observations(sim, self.slots)
        if self._actions is not None:  # finished worlds get 0 (their commands are discarded)
            act = self._actions(obs, ~sim.done)
        else:
            act = self.policy(obs)
        B, m, n = sim.state.obstacles.shape
        act = np.asarray(act, dtype=np.float64).reshape(B, self.slots, n)[:, :m]
        if not np.all(np.isfinite(act)):
            raise ValueError(f"adversary policy {self.name!r} returned NaN or inf actions")
        return np.clip(act, -1.0, 1.0) * sim.v_obstacle_max[:, None, None]

    def spec(self) -> str:
        return self.name
