"""Stable-Baselines3 vector environments directly over :class:`navgame.sim.batch.BatchSim` (no PettingZoo layer).

Two envs, both batch-first (one :class:`BatchSim` of ``n_worlds`` worlds, one numba kernel call per step, no
Python loop over worlds):

* :class:`ObstacleVecEnv`: the **obstacles** learn, with parameter sharing. Every obstacle of every world is
  one SB3 "env" slot: ``num_envs = n_worlds * m``, slot ``b * m + i`` is obstacle ``i`` of world ``b``. The
  robot runs the scenario's controller (the navigation function by default).
* :class:`RobotVecEnv`: the **robot** learns (one slot per world) against a scripted or learned adversary
  (the PPO robot baseline of ``baselines/``).
* :class:`navgame.envs.concat.ConcatVecEnv`: several of them as one VecEnv (one per scenario, with a common
  number of obstacle slots), so one policy trains on swarm4, fig4 and random worlds in every rollout.

What both share (the batch of worlds, seeds, ratio draws, the VecEnv plumbing) is :mod:`navgame.envs.batch`.

ObstacleVecEnv
--------------

=================  ========================================================================================
action space       ``Box(-1, 1, (n,))`` per obstacle, times the world's obstacle speed cap; the velocity's
                   norm is then capped at that speed (as :class:`navgame.policies.learned.PolicyAdversary` does,
                   so a trained policy behaves the same when it is used as ``adversary="ppo:PATH"``). With
                   ``base``: a residual, ``clip_norm(clip_norm(base) + residual_scale * a * cap, cap)``
                   (:func:`navgame.policies.learned.compose_residual`; ``a = 0`` plays the base exactly)
observation        :func:`navgame.sim.observations.obstacle_observations`: ego-centric, positions over ``rho0``, velocities
                   over their caps, radii, ``1 / speed_ratio``, time fraction; ``(4n + (m-1)n + 4,)`` float32;
                   with ``base`` the base's velocity for this obstacle over the cap appended (``n`` more, in
                   ``[-1, 1]``: :func:`navgame.policies.learned.residual_features`)
reward             zero-sum around capture, per world, shared by its obstacles (see below)
starting state     :meth:`navgame.game.scenarios.Scenario.sample_start` with one fresh seed per episode
episode end        capture or collision (``terminated``), timeout after ``horizon`` steps (``truncated``:
                   ``info["TimeLimit.truncated"] = True``); finished worlds restart at once (auto-reset) and
                   their slots' ``info["terminal_observation"]`` holds the last observation
=================  ========================================================================================

Rewards, termination and infos are :mod:`navgame.game.rules` (the same as the PettingZoo env's): per step and
world, shared by its obstacles, ``-1`` on capture, ``+collision_reward`` on a collision, plus the
potential-based shaping ``reward_shaping * (phi_t - phi_{t-1})``; the robot env pays the robot the opposite.
Infos of finished slots add ``terminal_observation`` and ``TimeLimit.truncated`` to the rules' numeric infos.

Speed ratios
------------

``speed_ratios`` (a list, a callable ``steps_done -> list``, or :class:`~navgame.envs.batch.LogUniform` ``(lo, hi)``, a continuous
log-uniform range) makes every world draw its speed ratio per episode
(from the episode's seed), so one policy trains over a range of ratios. The robot's cap stays at the
scenario's ``v_robot_max`` (at ``speed_ratio``) in every world and each world's *obstacle* cap is set to
``v_robot_max / ratio`` through :meth:`BatchSim.set_speed_caps`: the world whose ratio is ``speed_ratio`` is
exactly the plain scenario, the others the same game with the obstacles faster or slower. Scripted adversaries
read the per-world caps, and the observation's ``1 / speed_ratio`` feature is the world's own.

Seeding
-------

``seed`` (constructor or :meth:`seed`) fixes everything: episode ``e`` of the env (counted from construction
or the last :meth:`seed`, in the order episodes start, worlds in index order) uses start seed
``seed * 2**32 + e``; the start (``sample_start``), the ratio draw and the adversaries' randomness depend on
that seed only, and each world runs independently of the batch, so a run is reproducible.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvStepReturn

from navgame.compat import moved, renamed
from navgame.envs.batch import BatchVecEnv, RatioSpec, WorldBatch, finished_info
from navgame.game import scenarios
from navgame.game.rules import Rules
from navgame.game.scenarios import Scenario
from navgame.policies import Adversary, Controller, make_adversary
from navgame.policies.controllers import ExternalController, SafetyFilter
from navgame.policies.joint import check_action, joint_commands, joint_obs_dim, joint_observations
from navgame.policies.learned import (
    base_velocity,
    build_base,
    check_gate_base,
    compose_residual,
    residual_features,
    residual_gate,
)
from navgame.sim import DEFAULT_K, BatchSim, reset_hook
from navgame.sim.observations import (
    obstacle_obs_dim,
    obstacle_observations,
    robot_obs_dim,
    robot_observations,
)

__all__ = ["ObstacleVecEnv", "RobotVecEnv"]

FloatArray = NDArray[np.float64]


def _agent_velocity(sim: BatchSim) -> FloatArray:
    """The RL robot's controller: its velocity comes from the agent with every step, so a simulation of the
    robot without the agent (an adversary's forecast) is an error, not a robot standing still."""
    raise ValueError(
        "the RL robot's velocity comes from the agent at every step, so it cannot be simulated ahead: train it "
        "against adversaries that do not forecast the robot (not portfolio)"
    )


# ------------------------------------------------------------------------------ obstacle env


class ObstacleVecEnv(BatchVecEnv, VecEnv):
    """Obstacles as agents with parameter sharing over a :class:`BatchSim`; see the module docstring.

    Parameters
    ----------
    scenario:
        A scenario name (:func:`navgame.game.scenarios.make`) or a :class:`Scenario`.
    n_worlds:
        Worlds simulated at once; ``num_envs = n_worlds * m``.
    speed_ratio:
        ``v_robot_max / v_obstacle_max`` (default: the scenario's).
    speed_ratios:
        A list of ratios each world draws from per episode, or a callable ``steps_done -> list``
        (``steps_done`` counts world-steps of this env); ``None``: every world at ``speed_ratio``. Its former
        name ``ratios`` still works, with a FutureWarning.
    reward_shaping:
        Weight of the potential-based term ``phi_t - phi_{t-1}`` (0 switches it off).
    distance_shaping:
        Weight of a second potential-based term, ``(d_t - d_{t-1}) / rho0`` with ``d`` the robot's distance to
        the target center: the obstacles are paid for every centimetre they hold the robot off (dense where
        phi is flat, as at large k; telescopes over an episode; 0 switches it off).
    collision_reward:
        The obstacles' reward when the robot collides.
    seed:
        Base seed of the episode seeds (see :meth:`seed`).
    controller:
        The robot's controller spec (default: the scenario's).
    overrides:
        Further scenario overrides (``horizon``, ``k``, ...).
    base:
        Residual learning: a scripted adversary (spec such as ``"switch"`` or an :class:`Adversary`) whose
        velocity the action corrects (see the table above); ``None``: the action is the velocity.
    residual_scale:
        With ``base``: the largest correction per axis, as a fraction of the obstacle speed cap (> 0).
    residual_gate:
        With a forecasting ``base`` (a portfolio): the action corrects it only in the worlds where its last
        plan forecast no block (:func:`navgame.policies.learned.residual_gate`); elsewhere the base plays alone.
    block_reward:
        With ``residual_gate``: a world in which the correction was acting and whose base's re-plan now finds a
        block (its forecast, exact, is then what is played) ends its training episode there, the obstacles paid
        ``block_reward``: PPO is paid for steering a failed game to a state from which the base blocks. Worlds
        blocked from their start play on as without it (the base alone); ``None``: worlds run to their end.
    joint_slots:
        A *joint* policy (:mod:`navgame.policies.joint`) instead of a shared one: one slot per world
        (``num_envs = n_worlds``), observing :func:`~navgame.policies.joint.joint_observations` with this many
        obstacle slots and acting ``joint_slots * n`` numbers (slot ``i``'s ``n`` obstacle ``i``'s velocity
        over the cap or its reference point in the joint frame, as ``joint_action`` says:
        :func:`~navgame.policies.joint.joint_commands`; empty slots' actions are ignored); the world's reward
        once. No ``base``.
    joint_action:
        With ``joint_slots``: how the actions are read, ``"velocity"`` or ``"reference"``
        (:data:`navgame.policies.joint.ACTIONS`; a joint model's own is ``joint_of(model)["action"]``).

    =================  ========================================================================================
    option             with ``base``
    =================  ========================================================================================
    ``base``           spec or :class:`Adversary`; reset with the worlds (:func:`navgame.sim.reset_hook`); evaluated on the
                       whole batch for every observation (twice on a step where worlds restart), so it must be a
                       function of the state, as every scripted adversary is
    ``residual_scale`` ``0.5``: the policy moves each velocity component by at most half the cap
    observation        ``obs_dim = 4n + (m-1)n + 4 + n``; the observation space's bounds are ``[-1, 1]`` for the
                       ``n`` appended numbers (``-inf, inf`` for the rest, as without ``base``)
    =================  ========================================================================================
    """

    def __init__(
        self,
        scenario: str | Scenario = "swarm4",
        n_worlds: int = 16,
        speed_ratio: float | None = None,
        speed_ratios: RatioSpec = None,
        reward_shaping: float = 0.0,
        collision_reward: float = 1.0,
        seed: int = 0,
        controller: Any = None,
        distance_shaping: float = 0.0,
        overrides: dict[str, Any] | None = None,
        base: str | Adversary | None = None,
        residual_scale: float = 0.5,
        residual_gate: bool = False,
        block_reward: float | None = None,
        joint_slots: int | None = None,
        joint_action: str = "velocity",
        *,
        ratios: RatioSpec = None,
    ) -> None:
        speed_ratios = renamed("ObstacleVecEnv", "ratios", ratios, speed_ratios)
        if joint_slots is not None and (base is not None or int(joint_slots) < 1):
            raise ValueError(
                f"joint_slots must be >= 1 and has no residual base (a joint policy plays every obstacle "
                f"itself), got joint_slots={joint_slots!r}, base={base!r}"
            )
        self.joint_slots = None if joint_slots is None else int(joint_slots)
        self.joint_action = check_action(joint_action)
        if base is not None and not (float(residual_scale) > 0 and math.isfinite(float(residual_scale))):
            raise ValueError(f"residual_scale must be a finite number > 0, got {residual_scale!r}")
        self.base: Adversary | None = None if base is None else build_base(base)
        self.residual_scale = float(residual_scale)
        if residual_gate:
            if self.base is None:
                raise ValueError("residual_gate needs a base (a portfolio): pass base=...")
            check_gate_base(self.base)
        self.residual_gate = bool(residual_gate)
        self._gate: NDArray[np.bool_] | None = None
        if block_reward is not None and not (residual_gate and math.isfinite(float(block_reward))):
            raise ValueError(
                f"block_reward must be a finite number with residual_gate=True, got {block_reward!r} with "
                f"residual_gate={residual_gate!r}"
            )
        self.block_reward = None if block_reward is None else float(block_reward)
        scen = scenarios.resolve(scenario, speed_ratio, overrides)
        self._core = WorldBatch(scen, n_worlds, speed_ratios, seed, controller)
        p = scen.params
        self.m, self.n = p.m, p.n
        if self.m < 1:
            raise ValueError("the scenario has no obstacles: nothing to learn")
        if self.joint_slots is not None and self.m > self.joint_slots:
            raise ValueError(
                f"joint_slots={self.joint_slots} is fewer than the scenario's {self.m} obstacles; give at least "
                f"{self.m}"
            )
        self.per_world = 1 if self.joint_slots is not None else self.m
        """SB3 slots per world: one per obstacle (shared policy), or one (``joint_slots``: a joint policy)."""
        extra = self.n if self.base is not None else 0
        self.obs_dim = obstacle_obs_dim(p) + extra
        if self.joint_slots is not None:
            self.obs_dim = joint_obs_dim(self.n, self.joint_slots)
        self.rules = Rules(collision_reward=collision_reward, reward_shaping=reward_shaping)
        if not math.isfinite(float(distance_shaping)):
            raise ValueError(f"distance_shaping must be a finite number, got {distance_shaping!r}")
        self.distance_shaping = float(distance_shaping)
        lo = np.concatenate([np.full(self.obs_dim - extra, -np.inf), np.full(extra, -1.0)]).astype(np.float32)
        obs_space = spaces.Box(lo, -lo, (self.obs_dim,), np.float32)
        self._base_v: FloatArray | None = None
        act_space = spaces.Box(-1.0, 1.0, ((self.joint_slots or 1) * self.n,), np.float32)
        VecEnv.__init__(self, self._core.B * self.per_world, obs_space, act_space)
        self._actions: NDArray[np.float32] | None = None
        self._needs_reset = True

    def step_wait(self) -> VecEnvStepReturn:
        """Step every world once; finished worlds restart (auto-reset)."""
        c = self._core
        B, m, n, per = c.B, self.m, self.n, self.per_world
        if self.joint_slots is not None:
            s = c.sim.step(
                joint_commands(c.sim, self._take_actions((B, self.joint_slots * n)), self.joint_action)
            )
        elif self.base is None:
            a = self._take_actions((B, m, n))
            s = c.sim.step(np.clip(a, -1.0, 1.0) * c.sim.v_obstacle_max[:, None, None])
        else:
            a = self._take_actions((B, m, n))
            assert self._base_v is not None  # set by the observation the actions answer
            s = c.sim.step(compose_residual(self._base_v, a, self.residual_scale, c.sim, self._gate))
        c.steps_done += B
        r_world = self.rules.obstacle_reward(s.outcome, s.phi, c.phi_prev)
        c.phi_prev = s.phi.copy()
        if self.distance_shaping:
            d = c.target_distance()
            r_world = r_world + self.distance_shaping * (d - c.dist_prev)
            c.dist_prev = d
        gate_before = self._gate
        obs = self._obs()  # a forecasting base re-plans here: the gate is where it still forecasts a capture
        done_w = self.rules.done(s.outcome)
        if self.block_reward is not None:
            assert gate_before is not None and self._gate is not None
            # a re-plan found a member that blocks on the exact forecast; it now plays alone: a certain block
            found = gate_before & ~self._gate & ~done_w
            r_world = r_world + np.where(found, self.block_reward, 0.0)
            done_w = done_w | found
        rewards = np.repeat(r_world, per).astype(np.float32)
        dones = np.repeat(done_w, per)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if done_w.any():
            idx = np.flatnonzero(done_w)
            term = obs.reshape(B, per, -1)
            for b in idx.tolist():  # only the finished worlds: SB3 wants one info dict per slot
                for i in range(per):
                    infos[b * per + i] = finished_info(self.rules, c.sim, b, term[b, i])
            c.reset_subset(idx)
            if self.base is not None:
                reset_hook(self.base, c.sim, done_w)
            fresh = self._obs()
            obs = obs.reshape(B, per, -1)
            obs[idx] = fresh.reshape(B, per, -1)[idx]
            obs = obs.reshape(B * per, -1)
        return obs, rewards, dones, infos

    def _on_reset(self) -> None:
        if self.base is not None:
            self.base.reset(self._core.sim)

    def _obs(self) -> NDArray[np.float32]:
        sim = self._core.sim
        if self.joint_slots is not None:
            return joint_observations(sim, self.joint_slots)
        obs = obstacle_observations(sim)
        if self.base is not None:
            v = self._base_v = base_velocity(self.base, sim)
            if self.residual_gate:
                self._gate = residual_gate(self.base, sim)
            obs = np.concatenate([obs, residual_features(v, sim)], axis=-1)
        return obs.reshape(self._core.B * self.m, self.obs_dim)


# --------------------------------------------------------------------------------- robot env


class RobotVecEnv(BatchVecEnv, VecEnv):
    """The robot as the agent (one slot per world) against an adversary, over a :class:`BatchSim`.

    =================  ====================================================================================
    action space       ``Box(-1, 1, (n,))`` times the world's ``v_robot_max``, norm capped at it (held over
                       the step by the kernel, clearance-bounded substeps as for every controller)
    observation        :func:`navgame.sim.observations.robot_observations`, ``(2n + 2mn + m + 4,)`` float32
    reward             :mod:`navgame.game.rules`: ``+1`` capture, ``-1`` collision, ``0`` timeout,
                       ``- reward_shaping * (phi_t - phi_{t-1})`` every step (off at 0)
    episode end        as :class:`ObstacleVecEnv`
    =================  ====================================================================================

    ``adversary``: a spec (``"swarm:nu1=3,nu2=5"``, ``"ppo:PATH"``) or an :class:`Adversary`; default the
    scenario's. ``collision_penalty``: the robot's loss at a collision (:class:`~navgame.game.rules.Rules`).
    ``nf_features``: a ``k`` to append :func:`~navgame.sim.observations.navfn_features` (phi and the direction
    of ``-grad phi`` at that ``k``) to the observation (``n + 1`` more numbers). ``obstacle_slots``: observe
    that many obstacle slots, nearest first, phantoms in the empty ones
    (:func:`~navgame.sim.observations.pad_robot_observations`), so one policy plays any number of obstacles
    (several scenarios at once: :class:`ConcatVecEnv`); ``None``: the scenario's ``m`` in index order. ``safety_layer``: train
    behind the navigation-function safety filter (:class:`~navgame.policies.controllers.SafetyFilter` with
    that layer and ``safety_k``; 0: off). Other arguments as :class:`ObstacleVecEnv`.
    """

    def __init__(
        self,
        scenario: str | Scenario = "swarm4",
        n_worlds: int = 16,
        adversary: Any = None,
        speed_ratio: float | None = None,
        speed_ratios: RatioSpec = None,
        reward_shaping: float = 0.0,
        seed: int = 0,
        overrides: dict[str, Any] | None = None,
        collision_penalty: float = 1.0,
        nf_features: float | None = None,
        safety_layer: float = 0.0,
        safety_k: float = DEFAULT_K,
        obstacle_slots: int | None = None,
        *,
        ratios: RatioSpec = None,
    ) -> None:
        speed_ratios = renamed("RobotVecEnv", "ratios", ratios, speed_ratios)
        if obstacle_slots is not None and int(obstacle_slots) < 1:
            raise ValueError(f"obstacle_slots must be >= 1 (or None: the scenario's m), got {obstacle_slots}")
        scen = scenarios.resolve(scenario, speed_ratio, overrides)
        ctrl: Controller = ExternalController(_agent_velocity, name="rl")
        if safety_layer:
            ctrl = SafetyFilter(ctrl, layer=safety_layer, k=safety_k)
        self._core = WorldBatch(scen, n_worlds, speed_ratios, seed, ctrl)
        self.adversary = make_adversary(adversary if adversary is not None else scen.adversary)
        p = scen.params
        self.m, self.n = p.m, p.n
        self.nf_k = None if nf_features is None else float(nf_features)
        self.obstacle_slots = None if obstacle_slots is None else int(obstacle_slots)
        self.obs_dim = robot_obs_dim(p, self.nf_k, self.obstacle_slots)
        self.rules = Rules(reward_shaping=reward_shaping, collision_penalty=collision_penalty)
        obs_space = spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self.n,), np.float32)
        VecEnv.__init__(self, self._core.B, obs_space, act_space)
        self._actions: NDArray[np.float32] | None = None
        self._needs_reset = True

    def _on_reset(self) -> None:
        self.adversary.reset(self._core.sim)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every world once; finished worlds restart (auto-reset)."""
        c = self._core
        a = self._take_actions((c.B, self.n))
        rv = np.clip(a, -1.0, 1.0) * c.sim.v_robot_max[:, None]
        s = c.sim.step(np.asarray(self.adversary.act(c.sim), dtype=np.float64), robot_velocity=rv)
        c.steps_done += c.B
        rew = self.rules.robot_reward(s.outcome, s.phi, c.phi_prev)
        c.phi_prev = s.phi.copy()
        obs = self._obs()
        dones = self.rules.done(s.outcome)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            idx = np.flatnonzero(dones)
            for b in idx.tolist():
                infos[b] = finished_info(self.rules, c.sim, b, obs[b])
            c.reset_subset(idx)
            reset_hook(self.adversary, c.sim, dones)
            obs[idx] = self._obs()[idx]
        return obs, rew.astype(np.float32), dones, infos

    def _obs(self) -> NDArray[np.float32]:
        return robot_observations(self._core.sim, self.nf_k, self.obstacle_slots)


__getattr__ = moved(
    __name__,
    {
        "ConcatVecEnv": "navgame.envs.concat",
        "EPISODE_BLOCK": "navgame.envs.concat",
        "supersuit_vec_env": "navgame.envs.concat",
        "LogUniform": "navgame.envs.batch",
        "RatioSpec": "navgame.envs.batch",
    },
)
"""The names that moved out of this module in 0.3 still import from here, with a DeprecationWarning."""
