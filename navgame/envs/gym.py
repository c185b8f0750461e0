"""A single-agent :class:`gymnasium.Env`: the robot is the agent, an adversary spec drives the obstacles.

For CleanRL-, Tianshou- or SB3-style single-agent code. Registered ids (importing :mod:`navgame.envs` registers
them; ``gymnasium.make("navgame.envs:navgame/Robot-swarm4-v0")`` imports it for you)::

    import gymnasium
    import navgame.envs  # noqa: F401

    env = gymnasium.make("navgame/Robot-swarm4-v0", adversary="swarm:nu1=3,nu2=5", speed_ratio=2.0)
    obs, info = env.reset(seed=0)

==================  ====================================================================================
action space        ``Box(-1, 1, (n,), float32)``: the robot's velocity over its cap (``v = action *
                    v_robot_max``; the simulator clips the norm to the cap, any finite action is accepted)
observation         :func:`navgame.sim.observations.robot_observations` (``d = 2n + 2mn + m + 4``) in the finite
                    box of :func:`navgame.sim.observations.robot_obs_bounds` (every component provably inside)
reward              :mod:`navgame.game.rules`: ``+1`` capture, ``-1`` collision, ``0`` timeout, and
                    ``-reward_shaping * (phi_t - phi_{t-1})`` every step (potential-based, off at 0)
starting state      the scenario's start distribution; ``reset(seed=s)`` plays the benchmark's episode ``s``,
                    ``reset()`` draws the episode seed from ``self.np_random``
episode end         ``terminated`` at capture or collision, ``truncated`` at the game's timeout (the rules'
                    one definition, as in the PettingZoo env); ``info["outcome"]`` is the
                    :class:`navgame.sim.Outcome` code (a timeout means the robot was blocked)
arguments           ``scenario`` (name or Scenario), ``adversary`` (spec or object; ``"scenario"``, the
                    default, is the scenario's own), ``render_mode``, ``reward_shaping``, and every keyword
                    of :class:`navgame.envs.pettingzoo.NavGameParallelEnv` (``speed_ratio``, ``max_steps``,
                    ``k``, scenario overrides)
==================  ====================================================================================

It is the PettingZoo env with the robot as its only agent, so seeding, starts, ``options`` and rendering are
the same code.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from navgame.envs.pettingzoo import ROBOT, NavGameParallelEnv
from navgame.game.scenarios import Scenario
from navgame.policies import Adversary
from navgame.sim.observations import robot_obs_bounds

__all__ = ["RobotEnv", "ENV_IDS", "register_envs"]

ENV_IDS = {
    name: f"navgame/Robot-{name}-v0" for name in ("fig3", "fig4", "fig5", "swarm4", "sphero_lab", "random")
}
"""Scenario name -> registered gymnasium id."""


class RobotEnv(gymnasium.Env[NDArray[np.float32], NDArray[np.float32]]):
    """The robot against an adversary (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: str | Scenario = "swarm4",
        adversary: str | Adversary = "scenario",
        render_mode: str | None = None,
        reward_shaping: float = 0.0,
        **kwargs: Any,
    ) -> None:
        if adversary is None:
            raise ValueError("RobotEnv needs an adversary for the obstacles (default 'scenario': its own)")
        self._pz = NavGameParallelEnv(
            scenario,
            adversary=adversary,
            robot_agent=True,
            render_mode=render_mode,
            reward_shaping=reward_shaping,
            **kwargs,
        )
        self.params = p = self._pz.params
        self.scenario = self._pz.scenario
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": self._pz.metadata["render_fps"]}
        self.observation_space = gymnasium.spaces.Box(*robot_obs_bounds(p), dtype=np.float32)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (p.n,), np.float32)

    @property
    def adversary(self) -> Adversary:
        """The adversary driving the obstacles."""
        assert self._pz.adversary is not None
        return self._pz.adversary

    @property
    def episode_seed(self) -> int:
        """The scenario seed of the current episode (-1 before the first reset)."""
        return self._pz.episode_seed

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start an episode: ``(observation, info)``."""
        super().reset(seed=seed)
        ep_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**31 - 1))
        if seed is not None:
            self.action_space.seed(ep_seed)
        obs, infos = self._pz.reset(seed=ep_seed, options=options)
        return obs[ROBOT], infos[ROBOT]

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One simulator step with the robot's action."""
        obs, rew, term, trunc, infos = self._pz.step({ROBOT: action})
        return obs[ROBOT], float(rew[ROBOT]), bool(term[ROBOT]), bool(trunc[ROBOT]), infos[ROBOT]

    def render(self) -> NDArray[np.uint8] | None:
        """An (H, W, 3) frame for ``"rgb_array"``; a window for ``"human"``."""
        return self._pz.render()

    def close(self) -> None:
        """Close the render figure, if any."""
        self._pz.close()


def register_envs() -> None:
    """Register :data:`ENV_IDS` with gymnasium (lazy ``"module:Class"`` entry points; idempotent)."""
    for name, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="navgame.envs.gym:RobotEnv", kwargs={"scenario": name})
