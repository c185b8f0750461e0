"""The joint adversary: one policy that sees the whole world and moves every obstacle at once.

A shared ego-centric policy (:class:`navgame.policies.learned.PolicyAdversary`) gives each obstacle the same
map from its own view to its own velocity, so it cannot play a *role* in a formation (the cage's left wall, the
trap's lure). The joint policy observes the world as a set: a global part (robot, target, the speed ratio, the
time) and one *token* per obstacle, and outputs one velocity per token. Its network
(:mod:`navgame.policies.joint_net`) is equivariant to relabelling the obstacles: it treats the tokens as a set
(self-attention without positions), so permuting the obstacles permutes their velocities and nothing else, and
one network plays any obstacle count up to its number of ``slots`` (absent slots are masked out).

The frame (:func:`joint_frame`): every position and velocity is expressed after the rotation about the
workspace's centre that turns the direction from the target to the robot into the x axis (in the plane; the
identity in 3-D), and the actions are velocities in that frame (:func:`joint_velocities` turns them back).
The red team's geometry is defined relative to the target-robot line (a cage's centre on it, a cup's slots
about it), so in this frame it no longer turns with the robot, one thing less for the network to learn; and a
rotated world gives the rotated velocities exactly.

Observation (:func:`joint_observations`, float32, positions over ``rho0``, velocities over their caps, in the
frame):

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
radius                 1            ``rho_i / rho0``
present                1            1 for ``i < m``, 0 for an empty slot (whose other numbers are 0)
=====================  ===========  ==========================================================

The obstacles' own last velocities are left out on purpose: they are the policy's own previous actions, and
a policy cloned from a smooth teacher learns to repeat them (the "copycat" failure of behaviour cloning, Wen
et al. 2020): a low imitation error on the teacher's states, and a policy that never starts moving right.
The robot's velocity stays: it is the robot's answer, which tells its controller apart.

The action is ``slots * n`` numbers in ``[-1, 1]`` (empty slots' are ignored), read one of two ways
(:data:`ACTIONS`, :func:`joint_commands`):

- ``"velocity"``: slot ``i``'s ``n`` numbers are obstacle ``i``'s velocity over the world's
  ``v_obstacle_max``, in the frame;
- ``"reference"``: they are a point ``a * REFERENCE_SCALE * rho0`` of the frame, and obstacle ``i`` heads for
  it at full speed, or reaches it this step where it is closer than one step (the one-step tracking law of
  :func:`navgame.policies.adversaries.track`, which the cage, cups and traps use). The red team holds its
  formations with that law, whose velocity near a slot is ``(slot - o) / dt``: a function of the obstacle's
  position with a gain of ``1 / (v_o dt)`` (70-500 here), which a network imitating velocities cannot
  resolve; as a reference the same behaviour is the slot itself, a smooth function of the geometry.

A joint model is self-describing: its zip stores ``{"slots": S, "n": n, "action": A}`` as the model attribute
``navgame_joint`` (:data:`JOINT_ATTR`; no ``"action"``: ``"velocity"``), so ``ppo:PATH`` plays it as a :class:`JointAdversary` with nothing else
given (:func:`navgame.policies.learned.load_ppo_adversary`). It needs no forecast, so it plays wherever an
adversary spec goes, the RL robot's training env (:class:`navgame.envs.vec.RobotVecEnv`) included.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.policies.adversaries import Adversary, clip_norm, command_over_cap, track
from navgame.policies.inference import mean_actions
from navgame.sim import BatchSim

__all__ = [
    "ACTIONS",
    "JOINT_ATTR",
    "REFERENCE_REACH",
    "REFERENCE_SCALE",
    "JointAdversary",
    "check_action",
    "joint_commands",
    "joint_frame",
    "joint_layout",
    "joint_obs_dim",
    "joint_observations",
    "joint_of",
    "joint_targets",
    "joint_velocities",
]

JOINT_ATTR = "navgame_joint"
"""The model attribute that makes an SB3 model a joint adversary: ``{"slots": S, "n": n, "action": A}``."""

ACTIONS = ("velocity", "reference")
"""How a joint action is read (module docstring): a velocity over the cap, or a reference point."""

REFERENCE_SCALE = 1.25
"""A reference action ``a`` in ``[-1, 1]`` is the point ``a * REFERENCE_SCALE * rho0`` of the joint frame: the
workspace (radius ``rho0``) and a margin, so that a full-speed move towards the boundary stays expressible."""

REFERENCE_REACH = 0.25
"""A teacher's full-speed command becomes a reference at least this far ahead (over ``rho0``, where the box
allows) in :func:`joint_targets`: a student's small error in a far point barely turns the move."""


def joint_layout(n: int) -> tuple[int, int]:
    """(global size, token size) of the joint observation in ``n`` dimensions."""
    return 4 * n + 4, 3 * n + 2


def joint_obs_dim(n: int, slots: int) -> int:
    """Length of the joint observation: the global part and ``slots`` tokens."""
    g, t = joint_layout(n)
    return g + slots * t


def joint_of(model: Any) -> dict[str, Any] | None:
    """The model's joint layout ``{"slots": S, "n": n, "action": A}`` (``A`` of :data:`ACTIONS`; a model saved
    before reference actions existed has ``"velocity"``), or None for a model that is not a joint adversary."""
    meta = getattr(model, JOINT_ATTR, None)
    if not isinstance(meta, dict):
        return None
    action = check_action(str(meta.get("action", "velocity")))
    return {"slots": int(meta["slots"]), "n": int(meta["n"]), "action": action}


def check_action(action: str) -> str:
    """``action`` if it is one of :data:`ACTIONS`, else a one-line ValueError."""
    if action not in ACTIONS:
        raise ValueError(f"joint action kind {action!r} is unknown; use one of: {', '.join(ACTIONS)}")
    return action


def joint_frame(sim: BatchSim) -> NDArray[np.float64]:
    """Per world (B, n, n), the rotation into the joint observation's frame: in the plane, the one that turns
    the direction from the target to the robot into the x axis (about the workspace's centre, so the
    workspace is the same disk); the identity in other dimensions and where the robot sits on the target."""
    s = sim.state
    B, n = s.robot.shape
    R = np.broadcast_to(np.eye(n), (B, n, n)).copy()
    if n != 2:
        return R
    d = s.robot - s.target
    L = np.linalg.norm(d, axis=-1)
    ok = L > 1e-12
    c = np.where(ok, d[:, 0] / np.where(ok, L, 1.0), 1.0)
    si = np.where(ok, d[:, 1] / np.where(ok, L, 1.0), 0.0)
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = c, si, -si, c
    return R


def _rot(R: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``R v`` for points (B, n) or (B, k, n)."""
    if v.ndim == 2:
        return np.einsum("bij,bj->bi", R, v)
    return np.einsum("bij,bkj->bki", R, v)


def joint_observations(sim: BatchSim, slots: int) -> NDArray[np.float32]:
    """The joint observation (B, :func:`joint_obs_dim`) of every world (module docstring), in the frame of
    :func:`joint_frame`."""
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
    R = joint_frame(sim)
    x, xt, o = _rot(R, s.robot), _rot(R, s.target), _rot(R, s.obstacles)
    out = np.zeros((B, g + slots * t), np.float64)
    vo = sim.v_obstacle_max
    vr = sim.v_robot_max
    out[:, 0:n] = x / r0
    out[:, n : 2 * n] = xt / r0
    out[:, 2 * n : 3 * n] = (xt - x) / r0
    out[:, 3 * n : 4 * n] = _rot(R, s.robot_velocity) / vr[:, None]
    out[:, 4 * n] = p.target_radius / r0
    out[:, 4 * n + 1] = vo / vr
    out[:, 4 * n + 2] = s.t / (p.horizon * p.dt)
    out[:, 4 * n + 3] = m / slots
    tok = out[:, g:].reshape(B, slots, t)
    tok[:, :m, 0:n] = o / r0
    tok[:, :m, n : 2 * n] = (o - x[:, None]) / r0
    tok[:, :m, 2 * n : 3 * n] = (o - xt[:, None]) / r0
    tok[:, :m, 3 * n] = np.asarray(p.obstacle_radii) / r0
    tok[:, :m, 3 * n + 1] = 1.0
    return out.astype(np.float32)


def _from_frame(sim: BatchSim, act: NDArray[Any]) -> NDArray[np.float64]:
    """Joint actions (B, slots * n) of the present obstacles, checked finite, clipped to [-1, 1] and turned
    from the frame of :func:`joint_frame` into the world's: (B, m, n)."""
    B, m, n = sim.state.obstacles.shape
    a = np.asarray(act, dtype=np.float64).reshape(B, -1, n)[:, :m]
    if not np.all(np.isfinite(a)):
        raise ValueError("joint actions contain NaN or inf")
    return np.einsum("bji,bkj->bki", joint_frame(sim), np.clip(a, -1.0, 1.0))


def joint_velocities(sim: BatchSim, act: NDArray[Any]) -> NDArray[np.float64]:
    """Obstacle velocities (B, m, n) of joint actions (B, slots * n) given in the frame of
    :func:`joint_frame`: each clipped to [-1, 1], turned back into the world's frame, times the cap."""
    return _from_frame(sim, act) * sim.v_obstacle_max[:, None, None]


def joint_commands(sim: BatchSim, act: NDArray[Any], action: str = "velocity") -> NDArray[np.float64]:
    """Obstacle velocities (B, m, n, world frame, each within its cap) of joint actions (B, slots * n) read as
    ``action`` (:data:`ACTIONS`): :func:`joint_velocities`, or reference points (module docstring)."""
    if check_action(action) == "velocity":
        return joint_velocities(sim, act)
    ref = _from_frame(sim, act) * (REFERENCE_SCALE * sim.params.rho0)
    return clip_norm(track(sim, ref), sim.v_obstacle_max[:, None, None])


def joint_targets(
    sim: BatchSim, velocity: NDArray[np.float64], slots: int, action: str = "velocity"
) -> NDArray[np.float32]:
    """A teacher's velocities (B, m, n, world frame, as it returned them: the simulator caps them) as joint
    action targets (B, slots, n) in the frame of :func:`joint_frame` (empty slots 0), which
    :func:`joint_commands` with the same ``action`` turns back into the command the simulator executes.

    As velocities: :func:`~navgame.policies.adversaries.command_over_cap`. As references (``"reference"``): a
    velocity within the cap is the point it reaches this step; one beyond the cap is the point it aims at
    (``o + v dt``: a tracking teacher's own reference, its slot, a smooth function of the geometry); one
    exactly at the cap (a full-speed heading, which names no point) a point :data:`REFERENCE_REACH` along its
    ray. Never beyond the action box's edge, and never nearer than one step at the cap."""
    B, m, n = sim.state.obstacles.shape
    out = np.zeros((B, slots, n), np.float32)
    R = joint_frame(sim)
    v = np.asarray(velocity, np.float64)
    if check_action(action) == "velocity":
        out[:, :m] = _rot(R, command_over_cap(sim, v))
        return out
    p = sim.params
    scale = REFERENCE_SCALE * p.rho0
    cap = sim.v_obstacle_max[:, None]
    d = _rot(R, v) * p.dt  # the aimed displacement (B, m, n), frame
    L = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(L, 1e-300)[..., None]
    o = _rot(R, sim.state.obstacles) / scale  # the obstacle in box units, frame
    with np.errstate(divide="ignore", invalid="ignore"):  # the ray's distance to the box [-1, 1]^n's edge
        t_edge = np.where(u > 0, (1.0 - o) / u, np.where(u < 0, (-1.0 - o) / u, np.inf)).min(-1) * scale
    one = cap * p.dt  # one step at the cap
    edge = np.maximum(t_edge, one)
    at_cap = np.abs(L - one) <= 1e-6 * one  # a full-speed heading: no point of its own
    reach = np.where(
        at_cap,
        np.clip(np.maximum(L, REFERENCE_REACH * p.rho0), one, edge),
        np.where(L > one, np.clip(L, one, edge), L),  # beyond the cap: the point it aims at
    )
    out[:, :m] = o + u * (reach / scale)[..., None]
    return out


class JointAdversary(Adversary):
    """Plays a joint model (module docstring): one call of the network per step for the whole batch.

    ``policy`` is an SB3 model with a :data:`JOINT_ATTR` attribute, or a callable mapping joint observations
    (B, d) to actions (B, slots * n); give ``slots`` and ``n`` with a callable. ``actions``: the model's
    action function (``(obs, live) -> actions``, e.g. :class:`navgame.policies.joint_net.NumpyJoint`, which
    ``ppo:PATH`` passes); default its ``predict``. ``action``: how its actions are read (:data:`ACTIONS`;
    default the model's, ``"velocity"`` for a callable)."""

    def __init__(
        self,
        policy: Any,
        name: str = "joint",
        deterministic: bool = True,
        slots: int | None = None,
        n: int | None = None,
        actions: Any = None,
        action: str | None = None,
    ) -> None:
        meta = joint_of(policy)
        if meta is None and (slots is None or n is None):
            raise ValueError(
                f"adversary {name!r}: not a joint model (no {JOINT_ATTR!r} attribute); give slots and n for a "
                "callable policy"
            )
        self.slots = int(slots if slots is not None else meta["slots"])  # type: ignore[index]
        self.n = int(n if n is not None else meta["n"])  # type: ignore[index]
        self.action = check_action(action if action is not None else meta["action"] if meta else "velocity")
        self.policy = policy
        self.name = name
        self._actions: Any = actions
        if actions is None and hasattr(policy, "predict"):
            self._actions = mean_actions(policy, deterministic)

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """Check at the episode's start that the model fits the scenario (dimension and obstacle count)."""
        self._check(sim)

    def actions(self, obs: NDArray[np.float32], live: NDArray[np.bool_] | None = None) -> NDArray[Any]:
        """The policy's actions (N, slots * n) for joint observations (N, d), in the joint frame."""
        return self._actions(obs, live) if self._actions is not None else self.policy(obs)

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
        act = self.actions(joint_observations(sim, self.slots), ~sim.done)  # finished worlds get 0
        act = np.asarray(act, dtype=np.float64)
        if not np.all(np.isfinite(act)):
            raise ValueError(f"adversary policy {self.name!r} returned NaN or inf actions")
        return joint_commands(sim, act.reshape(sim.batch_size, self.slots * self.n), self.action)

    def spec(self) -> str:
        return self.name
