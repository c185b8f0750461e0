"""The PettingZoo game: a native :class:`pettingzoo.ParallelEnv` over :class:`navgame.sim.batch.BatchSim` with B = 1.

``parallel_env(**kwargs)`` gives the parallel form (``raw_env`` is the class), ``env(**kwargs)`` the AEC form
(``parallel_to_aec`` plus PettingZoo's order-enforcing wrapper). See :class:`NavGameParallelEnv` for the
spaces, rewards and arguments.

Example (the obstacles as agents with random actions, the robot running the navigation function)::

    from navgame.envs.pettingzoo import parallel_env

    env = parallel_env("fig4", speed_ratio=2.0)
    observations, infos = env.reset(seed=0)
    while env.agents:  # all agents stay alive until capture, collision or timeout
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
    print(infos["obstacle_0"]["outcome"], rewards)
"""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from navgame.envs.actions import checked_action, nonfinite_error, raise_bad_keys
from navgame.envs.rendering import EnvRenderer
from navgame.envs.spaces import LazySeedBox
from navgame.game.rules import Rules
from navgame.game.scenarios import Scenario
from navgame.game.scenarios import resolve as resolve_scenario
from navgame.game.starts import SeedBlocks
from navgame.policies import Adversary, make_adversary
from navgame.policies.controllers import ExternalController
from navgame.sim import RUNNING, RobotLaw, SimState
from navgame.sim import batch as _sim
from navgame.sim.observations import (
    observations_into,
    obstacle_obs_bounds,
    obstacle_obs_dim,
    robot_obs_bounds,
    robot_obs_dim,
    state_bounds,
)

__all__ = ["NavGameParallelEnv", "raw_env", "parallel_env", "env", "ROBOT"]

ROBOT = "robot"
"""The robot's agent name (``robot_agent=True``)."""

_START_KEYS = ("robot", "obstacles", "target", "heading")
_SEED_BLOCK = 32


def _zero_velocity(sim: _sim.BatchSim) -> NDArray[np.float64]:
    return np.zeros_like(sim.state.robot)


# ------------------------------------------------------------------------------------------ the env


class NavGameParallelEnv(ParallelEnv):
    """Obstacles (and optionally the robot) as PettingZoo agents in a navgame scenario.

    The robot runs the paper's navigation function (the scenario's controller) unless ``robot_agent=True``
    makes it an agent. One step is one simulator step of ``dt`` (velocities held over it, the robot's feedback
    law integrated in clearance-bounded substeps, obstacles kept valid by the simulator).

    ## Agents

    ===============================  ========================================================================
    arguments                        agents
    ===============================  ========================================================================
    default                          ``obstacle_0 .. obstacle_{m-1}``; the robot runs the navigation function
    ``robot_agent=True``             the obstacles and ``"robot"`` (its action replaces the controller)
    ``robot_agent=True, adversary``  only ``"robot"``; the adversary spec drives the obstacles (the PPO robot
                                     baseline trains on this)
    ===============================  ========================================================================

    All agents stay alive until the episode ends, then ``agents`` becomes ``[]`` (no agent leaves early).

    ## Action space

    ``Box(-1, 1, (n,), float32)`` for every agent: the velocity command over the speed cap,
    ``v = action * v_max`` with ``v_max = v_obstacle_max`` (obstacles) or ``v_robot_max`` (robot); the
    simulator clips ``|v|`` to ``v_max`` (so ``(1, 1)`` moves at ``v_max`` along the diagonal). Any finite
    action is accepted; NaN, inf, a wrong shape or a missing agent raise ``ValueError``.

    ## Observation space

    ``Box(low, high, (d,), float32)`` with finite bounds every observation provably satisfies
    (:func:`navgame.sim.observations.obstacle_obs_bounds`, :func:`~navgame.sim.observations.robot_obs_bounds`),
    normalized by ``rho0``: obstacle ``i`` sees
    :func:`navgame.sim.observations.obstacle_observations` (``d = 4n + (m - 1)n + 4``: own position, robot,
    target and the other obstacles relative to it, the robot's velocity, radii, ``1 / speed_ratio``, time
    fraction), the robot :func:`navgame.sim.observations.robot_observations` (``d = 2n + 2mn + m + 4``); the
    slice tables are in :mod:`navgame.sim.observations`.

    ## Rewards

    Zero-sum between the robot and each obstacle (:mod:`navgame.game.rules`, shared with the VecEnvs):

    ==========================  ==============  =====================================================
    event                       robot           each obstacle
    ==========================  ==============  =====================================================
    capture                     ``+1``          ``-1``
    collision                   ``-1``          ``+collision_reward`` (default 1)
    timeout / running           ``0``           ``0``
    shaping (every step)        ``-s dphi``     ``+s dphi``, ``s = reward_shaping``,
                                                ``dphi = phi_t - phi_{t-1}`` (potential-based)
    ==========================  ==============  =====================================================

    ``phi`` is the navigation function at the robot (``state.phi``, evaluated at ``report_k`` on the world
    scaled to ``rho0 = 1``; 1 after a collision, 0 at capture).

    ## Starting state

    ``scenario.sample_start([seed])``: the scenario's nominal start jittered per seed, or a random valid
    start (``random``). ``reset(seed=s)`` plays the benchmark's episode ``s``; ``reset()`` draws the episode
    seed from the env's ``np_random``. The same seed gives the same episode bit for bit. ``options`` may
    override ``robot``, ``obstacles`` (m, n), ``target`` and ``heading`` (validated; an invalid start raises
    :class:`navgame.InvalidWorldError`).

    ## Episode end

    * **terminated** (all agents): capture (the robot reaches the target sphere) or collision (the robot
      enters an obstacle or leaves the workspace; ``infos[a]["collided_with"]`` is 0 for the boundary, ``j + 1``
      for obstacle ``j``);
    * **truncated** (all agents): timeout after ``max_steps`` steps (default: the scenario's ``horizon``).

    ``infos[agent]`` (numbers only, so torchrl can build specs from them): ``outcome`` (an
    :class:`navgame.sim.Outcome` code: 0 running, 1 capture, 2 collision, 3 timeout;
    ``navgame.sim.OUTCOME_NAMES[code]`` is its name), ``collided_with`` (-1 none), ``min_clearance`` (over the
    episode, world units), ``phi``, ``t``, ``steps``, ``is_capture``, ``is_collision``.

    ## Arguments

    ======================  =============  ===============================================================
    argument                default        meaning
    ======================  =============  ===============================================================
    ``scenario``            ``"fig4"``     name (:mod:`navgame.game.scenarios`) or a :class:`Scenario`
    ``adversary``           ``None``       spec or :class:`Adversary` for scripted obstacles; needs
                                           ``robot_agent=True``; ``"scenario"`` uses the scenario's own
    ``speed_ratio``         ``None``       ``v_robot_max / v_obstacle_max`` (scenario default)
    ``robot_agent``         ``False``      the robot is an agent instead of running the navigation function
    ``render_mode``         ``None``       ``"human"`` (matplotlib window; without a display one
                                           ``UserWarning`` per process and nothing is drawn) or
                                           ``"rgb_array"``
    ``reward_shaping``      ``0.0``        ``s`` of the potential-based shaping ``s dphi``
    ``collision_reward``    ``1.0``        the obstacles' reward for a collision
    ``max_steps``           ``None``       episode length (sets the scenario's ``horizon``); alias
                                           ``max_cycles`` (PettingZoo's name)
    ``k``                   ``None``       the navigation function's k (scenario default)
    ``render_contours``     ``False``      draw phi contours when rendering (``True``: at ``report_k``;
                                           a number: that k)
    ``**scenario_overrides``               SimParams fields (``dt``, ``horizon``...) and scenario fields
                                           (``jitter``, ``target_motion``, ``m``, ``n``...); unknown names
                                           are an error
    ======================  =============  ===============================================================
    """

    metadata: dict[str, Any] = {
        "name": "navgame_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 20,
    }

    def __init__(
        self,
        scenario: str | Scenario = "fig4",
        adversary: str | Adversary | None = None,
        speed_ratio: float | None = None,
        robot_agent: bool = False,
        render_mode: str | None = None,
        reward_shaping: float = 0.0,
        collision_reward: float = 1.0,
        max_steps: int | None = None,
        k: float | None = None,
        render_contours: bool | float = False,
        max_cycles: int | None = None,
        **scenario_overrides: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        if max_cycles is not None:
            if max_steps is not None and max_steps != max_cycles:
                raise TypeError("pass max_steps or its alias max_cycles, not both")
            max_steps = max_cycles
        sc = resolve_scenario(scenario, speed_ratio, scenario_overrides, k=k, max_steps=max_steps)
        if adversary is not None and not robot_agent:
            raise ValueError(
                "adversary drives the obstacles, but without robot_agent=True the obstacles are the agents; "
                "pass robot_agent=True to train a robot against a scripted adversary, or leave adversary=None"
            )

        self.scenario = sc
        self.params = p = sc.params
        self.robot_agent = bool(robot_agent)
        self.render_mode = render_mode
        self.rules = Rules(collision_reward=collision_reward, reward_shaping=reward_shaping)
        self.render_contours = render_contours
        self.max_steps = p.horizon
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / p.dt))}

        if adversary == "scenario":
            adversary = sc.adversary
        self.adversary: Adversary | None = make_adversary(adversary) if adversary is not None else None
        controller = ExternalController(_zero_velocity, name="agent") if self.robot_agent else None
        self.sim = sc.make_sim(controller)

        m, n = p.m, p.n
        self.obstacle_agents = [f"obstacle_{j}" for j in range(m)]
        if self.robot_agent and self.adversary is not None:
            self.possible_agents = [ROBOT]
        elif self.robot_agent:
            self.possible_agents = self.obstacle_agents + [ROBOT]
        else:
            self.possible_agents = list(self.obstacle_agents)
        self.agents: list[str] = []
        self._obstacles_are_agents = self.adversary is None
        self._n_obst_agents = m if self._obstacles_are_agents else 0

        # one space object per agent (seeding one agent's space must not reseed another's), cached
        bounds_o, bounds_r = obstacle_obs_bounds(p), robot_obs_bounds(p)
        self.observation_spaces = {
            a: LazySeedBox(*(bounds_r if a == ROBOT else bounds_o), dtype=np.float32)
            for a in self.possible_agents
        }
        self.action_spaces = {a: LazySeedBox(-1.0, 1.0, (n,), np.float32) for a in self.possible_agents}
        self.state_space = gymnasium.spaces.Box(*state_bounds(p), dtype=np.float32)

        # hot-path constants
        self._act_shape = (n,)
        self._act_o = np.zeros((m, n))
        self._act_r = np.zeros(n)
        self._orad = np.asarray(p.obstacle_radii, np.float64)
        self._out_o_shape = (1, m, obstacle_obs_dim(p))
        self._out_r_shape = (1, robot_obs_dim(p))
        self._with_robot = self.robot_agent or RobotLaw(self.sim.controller.law).takes_velocity
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._episode_seed = -1
        self._starts: list[tuple[int, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = []
        self._seeded = SeedBlocks(self.scenario.sample_start, _SEED_BLOCK)  # reset(seed=...)'s starts
        self._phi_prev = 0.0
        self._state: SimState = None  # type: ignore[assignment]  # set by reset()
        self._renderer = (
            None
            if render_mode is None
            else EnvRenderer(render_mode, render_contours, self.metadata["render_fps"])
        )

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """The agent's observation space (the same object on every call)."""
        try:
            return self.observation_spaces[agent]
        except KeyError:
            raise KeyError(f"unknown agent {agent!r}; the agents are {self.possible_agents}") from None

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """The agent's action space (the same object on every call)."""
        try:
            return self.action_spaces[agent]
        except KeyError:
            raise KeyError(f"unknown agent {agent!r}; the agents are {self.possible_agents}") from None

    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator (episode seeds for ``reset()`` without a seed); seeded by ``reset(seed=...)``."""
        if self._np_random is None:  # made when first needed (a seeded reset only records its seed)
            self._np_random, self._np_random_seed = seeding.np_random(self._np_random_seed)
        return self._np_random

    @property
    def episode_seed(self) -> int:
        """The scenario seed of the current episode (-1 before the first reset)."""
        return self._episode_seed

    # ------------------------------------------------------------------ reset
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        """Start an episode; returns ``(observations, infos)``. See the class docstring (Starting state)."""
        if seed is not None:
            seed = int(seed)
            if seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed}")
            self._np_random, self._np_random_seed = None, seed  # seeding.np_random(seed), when first used
            for i, a in enumerate(self.possible_agents):
                self.action_spaces[a].seed(seed + i)
                self.observation_spaces[a].seed(seed + 1000 + i)
            self._starts.clear()
            ep_seed = seed
            seeds = np.array([ep_seed], np.int64)
            robot, obstacles, target = self._seeded(seed)
        else:
            if not self._starts:
                # episode seeds are drawn in blocks and their starts sampled in one vectorized call (the
                # starts are batch-independent): ~1 ms per reset saved; the sequence depends only on the seed
                block = self.np_random.integers(0, 2**31 - 1, size=_SEED_BLOCK)
                r, o, t = self.scenario.sample_start(block)
                self._starts.extend(
                    (int(block[i]), r[i : i + 1], o[i : i + 1], t[i : i + 1]) for i in range(_SEED_BLOCK)
                )
                self._starts.reverse()
            ep_seed, robot, obstacles, target = self._starts.pop()
            seeds = np.array([ep_seed], np.int64)
        self._episode_seed = ep_seed
        heading = None
        if options:
            unknown = set(options) - set(_START_KEYS)
            if unknown:
                warnings.warn(
                    f"reset options {sorted(unknown)} are ignored; navgame understands {list(_START_KEYS)}",
                    stacklevel=2,
                )
            if options.get("robot") is not None:
                robot = np.asarray(options["robot"], np.float64).reshape(1, self.params.n)
            if options.get("obstacles") is not None:
                obstacles = np.asarray(options["obstacles"], np.float64).reshape(
                    1, self.params.m, self.params.n
                )
            if options.get("target") is not None:
                target = np.asarray(options["target"], np.float64).reshape(1, self.params.n)
            heading = options.get("heading")
        sim = self.sim
        sim.reset(seeds, robot, obstacles, target, heading)
        if self.adversary is not None:
            self.adversary.reset(sim)
        s = sim.state
        assert s is not None
        self._state = s
        self._phi_prev = float(s.phi[0])
        self.agents = self.possible_agents[:]
        if self._renderer is not None:
            self._renderer.start(s)
        obs = self._observations()
        info = self.rules.info(s, 0)
        return obs, {a: dict(info) for a in self.agents}

    # ------------------------------------------------------------------- step
    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, NDArray[np.float32]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """One simulator step with every live agent's action; see the class docstring."""
        agents = self.agents
        if not agents:
            raise RuntimeError(
                "step() called with no live agents: the episode is over (or reset() was never called); "
                "call reset()"
            )
        if len(actions) != len(agents):
            raise_bad_keys(actions, agents)
        shp = self._act_shape
        act_o = self._act_o
        nob = self._n_obst_agents
        for i in range(nob):
            ag = agents[i]
            a = actions[ag] if ag in actions else None
            if a.__class__ is not np.ndarray or a.shape != shp:
                a = checked_action(actions, ag, shp, agents)
            act_o[i] = a
        if self.robot_agent:
            self._act_r[:] = checked_action(actions, ROBOT, shp, agents)
        sim = self.sim
        s = self._state
        p = self.params
        if self._obstacles_are_agents:
            src, scale = act_o, float(sim.v_obstacle_max[0])
        else:
            assert self.adversary is not None
            vel = np.asarray(self.adversary.act(sim), dtype=np.float64)
            if vel.shape != (1, p.m, p.n):
                raise ValueError(
                    f"adversary {self.adversary.spec()!r} returned shape {vel.shape}, expected (1, {p.m}, {p.n})"
                )
            src, scale = vel[0], 1.0
        with_robot = self._with_robot
        if with_robot and not self.robot_agent:  # an external scenario controller (ppo:, orca)
            self._act_r[:] = np.asarray(sim.controller.velocity(sim), np.float64).reshape(p.n)
            scale_r = 1.0
        else:
            scale_r = float(sim.v_robot_max[0])
        if with_robot and not np.isfinite(self._act_r).all():
            raise nonfinite_error(self._who(p.m))
        rv = self._act_r[None] if with_robot else None
        try:  # the simulator checks the velocities are finite before it writes anything
            sim.step(src[None], rv, obstacle_scale=scale, robot_scale=scale_r)
        except ValueError:
            if np.isfinite(src).all():
                raise
            raise nonfinite_error(self._who(int(np.argmin(np.isfinite(src).all(axis=-1))))) from None
        outcome = int(s.outcome[0])
        rules = self.rules
        phi_prev = self._phi_prev
        phi = self._phi_prev = float(s.phi[0])
        obs = self._observations()
        rewards = dict.fromkeys(agents[:nob], float(rules.obstacle_reward(outcome, phi, phi_prev)))
        if self.robot_agent:
            rewards[ROBOT] = float(rules.robot_reward(outcome, phi, phi_prev))
        terminations = dict.fromkeys(agents, bool(rules.terminated(outcome)))
        truncations = dict.fromkeys(agents, bool(rules.truncated(outcome)))
        info = rules.info(s, 0)
        infos = {a: dict(info) for a in agents}
        if self._renderer is not None:
            self._renderer.record(s)
            if self.render_mode == "human":
                self.render()
        if outcome != RUNNING:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _who(self, idx: int) -> str:
        """Who gave the action of obstacle ``idx`` (``m``: the robot), for an error message."""
        if idx == self.params.m:
            return ROBOT if self.robot_agent else f"the scenario's controller {self.sim.controller.name!r}"
        if self._obstacles_are_agents:
            return self.obstacle_agents[idx]
        return f"obstacle {idx} of adversary {self.adversary.spec()!r}"  # type: ignore[union-attr]

    # -------------------------------------------------------- observations
    def _observations(self) -> dict[str, NDArray[np.float32]]:
        want_o = self._obstacles_are_agents
        want_r = self.robot_agent
        out_o = np.empty(self._out_o_shape, np.float32) if want_o else None
        out_r = np.empty(self._out_r_shape, np.float32) if want_r else None
        observations_into(self.sim, out_o, out_r)
        obs: dict[str, NDArray[np.float32]] = (
            dict(zip(self.obstacle_agents, out_o[0])) if out_o is not None else {}
        )
        if out_r is not None:
            obs[ROBOT] = out_r[0]
        return obs

    def state(self) -> NDArray[np.float32]:
        """Global state: robot, obstacles, target over rho0, robot velocity over ``v_robot_max``, time fraction."""
        s = self.sim.state
        p = self.params
        r0 = p.rho0
        return np.concatenate(
            [
                s.robot[0] / r0,
                s.obstacles[0].ravel() / r0,
                s.target[0] / r0,
                s.robot_velocity[0] / p.v_robot_max,
                [s.t[0] / (p.horizon * p.dt)],
            ]
        ).astype(np.float32)

    # ------------------------------------------------------------------ render
    def render(self) -> NDArray[np.uint8] | None:
        """Draw the world (workspace, obstacles, target, robot, trails; phi contours with
        ``render_contours``): an (H, W, 3) uint8 array for ``"rgb_array"``, a window for ``"human"``."""
        if self._renderer is None:
            gymnasium.logger.warn(
                "render() called without a render_mode; pass render_mode='rgb_array' or 'human' to the env"
            )
            return None
        if self.sim.batch_size == 0:
            raise RuntimeError("call reset() before render()")
        return self._renderer.draw(self.sim.state, self.params, self.scenario.name)

    def close(self) -> None:
        """Close the render figure (if any)."""
        if self._renderer is not None:
            self._renderer.close()


raw_env = NavGameParallelEnv


def parallel_env(scenario: str | Scenario = "fig4", **kwargs: Any) -> NavGameParallelEnv:
    """The parallel environment (PettingZoo's factory convention); every argument is
    :class:`NavGameParallelEnv`'s."""
    return NavGameParallelEnv(scenario, **kwargs)


def env(scenario: str | Scenario = "fig4", **kwargs: Any) -> AECEnv:
    """The AEC form: :func:`parallel_env` (same arguments) through ``parallel_to_aec`` (with PettingZoo's
    order enforcing).

    Actions are not clipped to the box by a wrapper: like the parallel env, any finite action is accepted and
    the simulator clips the velocity's norm to the speed cap.
    """
    return parallel_to_aec(parallel_env(scenario, **kwargs))
