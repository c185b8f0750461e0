"""The robot's training environment: navgame's :class:`~navgame.envs.vec.RobotVecEnv` with a per-episode mix
of adversaries (:class:`MixedAdversary`) and a potential-based progress term (:class:`ProgressShaping`), one
per scenario in a :class:`~navgame.envs.concat.ConcatVecEnv` (:func:`make_env`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

from baselines.robot_config import RobotTrainConfig, resolve_adversary
from navgame.envs.batch import LogUniform
from navgame.envs.concat import ConcatVecEnv
from navgame.envs.vec import RobotVecEnv
from navgame.policies import Adversary, make_adversary
from navgame.sim import BatchSim, reset_hook

__all__ = ["MixedAdversary", "ProgressShaping", "progress_shaping", "robot_env", "make_env"]


class MixedAdversary(Adversary):
    """Several adversaries at once: world ``b``'s current episode uses ``adversaries[seed_b % k]``.

    Every adversary acts on the whole batch and the rows are picked per world; the choice depends only on the
    episode's seed, so it is batch-independent and changes from episode to episode.
    """

    name = "mixed"

    def __init__(self, specs: Sequence[str | Adversary]) -> None:
        if not specs:
            raise ValueError("MixedAdversary needs at least one adversary")
        self.adversaries = [make_adversary(s) for s in specs]
        self.specs = [s if isinstance(s, str) else s.spec() for s in specs]

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        for a in self.adversaries:
            reset_hook(a, sim, mask)

    def which(self, sim: BatchSim) -> NDArray[np.int64]:
        """Index of the adversary each world uses, (B,)."""
        return np.asarray(sim.state.seeds % len(self.adversaries), dtype=np.int64)

    def act(self, sim: BatchSim) -> NDArray[np.float64]:
        if len(self.adversaries) == 1:
            return np.asarray(self.adversaries[0].act(sim), dtype=np.float64)
        idx = self.which(sim)
        out = np.zeros_like(sim.state.obstacles)
        for i, a in enumerate(self.adversaries):
            rows = idx == i
            if rows.any():
                out[rows] = np.asarray(a.act(sim), dtype=np.float64)[rows]
        return out

    def spec(self) -> str:
        return ",".join(self.specs)


class ProgressShaping(VecEnvWrapper):
    """``venv`` with ``weight * (d_{t-1} - d_t)`` added to the reward, ``d`` the robot-target distance over rho0
    (:func:`progress_shaping`)."""

    def __init__(self, venv: Any, n: int, weight: float = 1.0) -> None:
        super().__init__(venv)
        self._n = n
        self._weight = weight
        self._d = np.zeros(self.num_envs)

    def _dist(self, obs: Any) -> NDArray[np.float64]:
        return np.linalg.norm(np.asarray(obs, np.float64)[..., self._n : 2 * self._n], axis=-1)

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._d = self._dist(obs)
        return obs

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        d_new = self._dist(obs)
        d_end = d_new.copy()
        for b in np.flatnonzero(dones):
            d_end[b] = self._dist(infos[b]["terminal_observation"])
        rew = rew + (self._weight * (self._d - d_end)).astype(np.float32)
        self._d = d_new
        return obs, rew, dones, infos


def progress_shaping(venv: Any, n: int, weight: float = 1.0) -> Any:
    """Wrap ``venv`` so that ``weight * (d_{t-1} - d_t)`` is added to the reward, ``d`` the robot-target
    distance over rho0.

    ``d`` is read from the robot observation (slice ``n:2n`` is ``(x_T - x) / rho0``); at an episode's end
    ``d_t`` comes from ``terminal_observation``. The term telescopes to ``weight * (d_0 - d_T)`` per episode:
    potential-based shaping (Ng et al. 1999) that only densifies the sparse capture / collision signal.
    """
    return ProgressShaping(venv, n, weight)


def robot_env(cfg: RobotTrainConfig, seed: int) -> Any:
    """The game of the run: :class:`navgame.envs.vec.RobotVecEnv` with the adversary mix, episode seeds from
    ``seed``; over several :attr:`~RobotTrainConfig.scenarios`, one such env per scenario (the worlds split
    evenly, the first ones taking the remainder) in a :class:`~navgame.envs.concat.ConcatVecEnv`."""

    cfg.check_scenarios()
    names = cfg.scenario_list()
    share, extra = divmod(cfg.n_worlds, len(names))
    envs = [
        RobotVecEnv(
            name,
            n_worlds=share + (i < extra),
            adversary=MixedAdversary([resolve_adversary(a, name) for a in cfg.adversary_list()]),
            speed_ratio=cfg.speed_ratio,
            speed_ratios=LogUniform(*map(float, cfg.ratio_range)) if cfg.ratio_range else cfg.speed_ratios,
            reward_shaping=cfg.phi_shaping,
            seed=seed,
            overrides=cfg.scenario_overrides() or None,
            collision_penalty=cfg.collision_penalty,
            nf_features=cfg.nf_features or None,
            safety_layer=cfg.safety_layer,
            obstacle_slots=cfg.slots(),
        )
        for i, name in enumerate(names)
    ]
    return ConcatVecEnv(envs) if cfg.scenarios else envs[0]


def make_env(cfg: RobotTrainConfig) -> Any:
    """The training VecEnv: :func:`robot_env`, ``VecMonitor`` (episode statistics with ``is_capture`` /
    ``is_collision``) and the progress shaping."""

    env = robot_env(cfg, cfg.seed)
    venv: Any = VecMonitor(env, info_keywords=("is_capture", "is_collision"))
    if cfg.progress_shaping:
        venv = progress_shaping(venv, env.n, cfg.progress_shaping)
    return venv
