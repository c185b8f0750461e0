"""A learned robot: an SB3 PPO policy on :func:`navgame.sim.observations.robot_observations`, as a navgame controller.

==================  ==========================================================================================
what                value
==================  ==========================================================================================
mode                3 (external): one velocity per step, held by the simulator with clearance-bounded substeps
observation         :func:`navgame.sim.observations.robot_observations` (normalized by rho0 and the speed caps),
                    followed by :func:`~navgame.sim.observations.navfn_features` (phi, direction of -grad phi)
                    for models trained with ``--nf-features K`` (the model's zip records ``K``); recast for
                    ``S`` obstacle slots, nearest first, for models trained over several scenarios
                    (``obstacle_slots``; the zip records ``S``): such a robot plays any number of obstacles
action              ``[-1, 1]^n``, clipped, times the world's robot cap (``sim.v_robot_max``, per world; the
                    simulator then caps the norm at it)
policy              deterministic (the mean action)
==================  ==========================================================================================

Build it with ``make_controller("ppo:PATH/TO/model.zip")`` or :class:`PPORobotController`; behind the
navigation-function safety filter with ``"nfsafe:ppo:PATH"`` (:class:`navgame.policies.controllers.SafetyFilter`). The shipped model
is ``baselines/models/ppo_robot_swarm4.zip`` (``navgame train-robot`` makes new ones).

Inside :class:`~navgame.sim.batch.BatchSim` the controller is asked for its velocity during ``step``, after the
obstacles' commands for the step are stored in ``state.obstacle_velocity``; the training environment
(:class:`navgame.envs.vec.RobotVecEnv`) observes the state *after* a step, when that array holds the previous
step's velocities. The controller therefore shows the policy the previous step's obstacle velocities (zero at
an episode's first step), so its observations are exactly those it was trained on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.policies.controllers import Controller
from navgame.policies.inference import mean_actions
from navgame.policies.learned import check_obs_dim, load_sb3_model, obstacles_from_size
from navgame.sim import BatchSim, RobotLaw
from navgame.sim.observations import robot_obs_dim, robot_observations

__all__ = [
    "PPORobotController",
    "load_robot_model",
    "robot_action_to_velocity",
    "NF_FEATURES_ATTR",
    "OBSTACLE_SLOTS_ATTR",
]

NF_FEATURES_ATTR = "navgame_nf_features"
"""The model attribute (saved in its zip by ``navgame train-robot``) holding the ``k`` of its navigation-function
features, or None for a model without them."""

OBSTACLE_SLOTS_ATTR = "navgame_obstacle_slots"
"""The model attribute (saved in its zip by ``navgame train-robot``) holding its number of obstacle slots
(:func:`navgame.sim.observations.pad_robot_observations`), or None for a model that observes its scenario's
``m`` obstacles in index order."""

FloatArray = NDArray[np.float64]


_FIX = (
    "train one with `navgame train-robot --out DIR` and pass 'ppo:DIR/model.zip', or use the shipped "
    "'ppo:baselines/models/ppo_robot_swarm4.zip'"
)


def load_robot_model(path: str | Path) -> Any:
    """Load an SB3 PPO robot from ``path`` on the CPU; a missing or corrupt file is an error naming the fix."""
    return load_sb3_model(path, _FIX)


def robot_action_to_velocity(action: NDArray[Any], v_robot_max: float | NDArray[np.float64]) -> FloatArray:
    """Policy actions (B, n) in ``[-1, 1]^n`` (clipped) to robot velocities in world units; ``v_robot_max`` a
    number or per-world caps (B,)."""
    a = np.asarray(action, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError("the robot policy returned NaN or inf actions")
    cap = np.asarray(v_robot_max, dtype=np.float64)
    return np.clip(a, -1.0, 1.0) * (cap[:, None] if cap.ndim == 1 else cap)


class PPORobotController(Controller):
    """The robot driven by an SB3 PPO policy (deterministic), see the module docstring.

    Parameters
    ----------
    path:
        The model ``.zip`` (``navgame train-robot`` writes ``DIR/model.zip``).
    deterministic:
        Act with the policy's mean (default) or sample.
    """

    law = RobotLaw.EXTERNAL
    name = "ppo"

    def __init__(self, path: str | Path = "", deterministic: bool = True) -> None:
        if not str(path):
            raise ValueError("the ppo controller needs a model path: 'ppo:PATH/TO/model.zip'")
        self.path = str(path)
        self.deterministic = deterministic
        self.model = load_robot_model(path)
        nf = getattr(self.model, NF_FEATURES_ATTR, None)
        self.nf_k: float | None = None if nf is None else float(nf)
        slots = getattr(self.model, OBSTACLE_SLOTS_ATTR, None)
        self.slots: int | None = None if slots is None else int(slots)
        self._prev_ov: FloatArray | None = None
        self._actions = mean_actions(self.model, deterministic)  # bit for bit model.predict, fast

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """Check that the model's observation and action sizes fit the scenario (a new batch, ``mask`` None);
        restarted worlds (``mask``) observe zero obstacle velocities at their first step, as after a reset."""
        if mask is not None and self._prev_ov is not None and self._prev_ov.shape[0] == mask.shape[0]:
            self._prev_ov[mask] = 0.0
            return
        self._prev_ov = None
        p = sim.params
        n = p.n
        fix = "train one for it with `navgame train-robot --scenario NAME`"
        extra = robot_obs_dim(p, self.nf_k) - robot_obs_dim(p)
        check_obs_dim(
            self.model,
            robot_obs_dim(p, self.nf_k, self.slots),
            f"this scenario ({p.m} obstacles in {n}-D)",
            lambda d: obstacles_from_size(
                d - extra, n, 2 * n + 4, 2 * n + 1
            ),  # robot_obs_dim: 2n + 2mn + m + 4
            fix=fix,
        )
        act_shape = tuple(self.model.action_space.shape or ())
        if act_shape != (n,):
            raise ValueError(
                f"PPO robot {self.path!r} acts in {act_shape} but this scenario is {n}-D (actions ({n},)); {fix}"
            )

    def velocity(self, sim: BatchSim) -> FloatArray:
        """The policy's velocity for every world, (B, n)."""
        s = sim.state
        cur = s.obstacle_velocity
        prev = self._prev_ov
        if prev is None or prev.shape != cur.shape:
            prev = np.zeros_like(cur)
        prev[s.steps == 0] = 0.0  # a (re)started world: RobotVecEnv observes zero velocities after reset
        obs = robot_observations(sim, self.nf_k, self.slots, obstacle_velocity=prev)
        prev[:] = cur  # the buffer now holds this step's velocities, shown at the next step
        self._prev_ov = prev
        done = sim.done
        action = self._actions(obs, ~done)  # finished worlds' rows are skipped (and set to 0 below)
        caps = getattr(sim, "v_robot_max", None)  # per-world caps where the simulator has them
        v = robot_action_to_velocity(
            np.asarray(action).reshape(obs.shape[0], sim.params.n),
            sim.params.v_robot_max if caps is None else np.asarray(caps, np.float64),
        )
        v[done] = 0.0
        return v

    def spec(self) -> str:
        return f"ppo:{self.path}"
