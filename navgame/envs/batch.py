"""What the SB3 vector environments over :class:`~navgame.sim.batch.BatchSim` share: the batch of worlds
with its per-episode seeds and per-world speed ratios (:class:`WorldBatch`), the VecEnv plumbing
(:class:`BatchVecEnv`) and the ratio ranges (:class:`LogUniform`). The environments themselves are
:mod:`navgame.envs.vec` (obstacles or robot as the agent) and :mod:`navgame.envs.concat` (several as one);
their docstrings describe seeding and speed ratios.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from navgame.core import rng
from navgame.game.rules import Rules
from navgame.game.scenarios import Scenario
from navgame.game.starts import SeedBlocks
from navgame.sim import TIMEOUT, BatchSim

__all__ = [
    "BatchVecEnv",
    "LogUniform",
    "RATIO_STREAM",
    "RatioSpec",
    "SEED_STRIDE",
    "WorldBatch",
    "finished_info",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LogUniform:
    """Speed ratios drawn log-uniformly from ``[lo, hi]`` per episode: one policy covers the whole range."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        if not (0 < self.lo <= self.hi and math.isfinite(self.hi)):
            raise ValueError(f"a ratio range needs 0 < lo <= hi < inf, got [{self.lo}, {self.hi}]")


RatioSpec = Sequence[float] | Callable[[int], Sequence[float]] | LogUniform | None

SEED_STRIDE = 2**32
"""Run seed ``s`` gives episode ``e`` the start seed ``s * SEED_STRIDE + e``."""
RATIO_STREAM = 31_337
"""The random stream (:mod:`navgame.core.rng`) of an episode's speed-ratio draw."""
START_BLOCK = 64
"""Starts are sampled for this many consecutive episode seeds at once (:class:`~navgame.game.starts.SeedBlocks`):
a training env restarts its worlds one or two at a time, and on swarm4 a block of 64 costs what about five
single starts do."""


class WorldBatch:
    """The batch, per-episode seeds and per-world speed ratios; used by both VecEnvs."""

    def __init__(
        self, scen: Scenario, n_worlds: int, speed_ratios: RatioSpec, seed: int, controller: Any
    ) -> None:
        if n_worlds < 1:
            raise ValueError(f"n_worlds must be >= 1, got {n_worlds}")
        self.scenario = scen
        self.B = int(n_worlds)
        self.ratio = scen.speed_ratio
        if not math.isfinite(self.ratio):
            raise ValueError("the scenario's obstacles are immobile (v_obstacle_max = 0): nothing to learn")
        self.v_robot = scen.params.v_robot_max
        self.speed_ratios = speed_ratios
        if speed_ratios is not None and not isinstance(speed_ratios, LogUniform):
            self.ratio_list(0)  # validate now
        self.sim: BatchSim = scen.make_sim(controller)
        self.seed_base = int(seed) * SEED_STRIDE
        self.episode_counter = 0
        self.steps_done = 0
        self.world_ratio = np.full(self.B, self.ratio)
        self.phi_prev = np.zeros(self.B)
        self.dist_prev = np.zeros(self.B)
        self.starts = SeedBlocks(scen.sample_start, START_BLOCK)  # episode seeds are consecutive

    def ratio_list(self, steps: int) -> list[float]:
        spec = self.speed_ratios
        vals = list(spec(steps) if callable(spec) else spec)  # type: ignore[arg-type]
        if not vals or not all(float(r) > 0 and math.isfinite(float(r)) for r in vals):
            raise ValueError(
                f"speed_ratios must be a non-empty list of positive finite speed ratios, got {vals}"
            )
        return [float(r) for r in vals]

    def set_seed(self, seed: int) -> None:
        if seed is None or int(seed) < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self.seed_base = int(seed) * SEED_STRIDE
        self.episode_counter = 0

    def next_seeds(self, k: int) -> NDArray[np.int64]:
        s = self.seed_base + self.episode_counter + np.arange(k, dtype=np.int64)
        self.episode_counter += k
        return s

    def draw_ratios(self, seeds: NDArray[np.int64]) -> FloatArray:
        if self.speed_ratios is None:
            return np.full(seeds.shape[0], self.ratio)
        if isinstance(self.speed_ratios, LogUniform):
            lo, hi = math.log(self.speed_ratios.lo), math.log(self.speed_ratios.hi)
            return np.exp(lo + (hi - lo) * rng.uniform(seeds, RATIO_STREAM, ()))
        vals = np.asarray(self.ratio_list(self.steps_done))
        u = rng.uniform(seeds, RATIO_STREAM, ())
        return vals[np.minimum((u * len(vals)).astype(np.int64), len(vals) - 1)]

    def reset_all(self) -> NDArray[np.int64]:
        seeds = self.next_seeds(self.B)
        self.sim.reset(seeds, *self.starts.run(seeds))
        self._set_ratios(np.arange(self.B), seeds)
        self.phi_prev = self.sim.state.phi.copy()
        self.dist_prev = self.target_distance()
        return seeds

    def target_distance(self) -> FloatArray:
        """The robot's distance to the target center over rho0, per world."""
        s = self.sim.state
        return np.linalg.norm(s.robot - s.target, axis=1) / self.scenario.params.rho0

    def reset_subset(self, idx: NDArray[np.int64]) -> NDArray[np.int64]:
        seeds = self.next_seeds(idx.shape[0])
        self._set_ratios(
            idx, seeds
        )  # first: the restarted worlds' hooks see their new caps (reset keeps them)
        self.sim.reset_worlds(idx, seeds, *self.starts.run(seeds))
        self.phi_prev[idx] = self.sim.state.phi[idx]
        self.dist_prev[idx] = self.target_distance()[idx]
        return seeds

    def _set_ratios(self, idx: NDArray[np.int64], seeds: NDArray[np.int64]) -> None:
        if self.speed_ratios is None:
            return
        self.world_ratio[idx] = self.draw_ratios(seeds)
        self.sim.set_speed_caps(idx, v_obstacle_max=self.v_robot / self.world_ratio[idx])


class BatchVecEnv:
    """SB3 VecEnv plumbing for envs that are one object (no sub-envs): attributes live on the VecEnv."""

    num_envs: int
    render_mode: str | None = None
    _core: WorldBatch
    _needs_reset: bool
    _actions: NDArray[np.float32] | None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The env's attribute ``attr_name``, once per requested slot (all slots share one env)."""
        val = getattr(self, attr_name)
        return [val for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the env (shared by all slots)."""
        setattr(self, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the env once and return its result for every requested slot."""
        out = getattr(self, method_name)(*method_args, **method_kwargs)
        return [out for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """No slot is a wrapped gym env."""
        return [False for _ in self._indices(indices)]

    def close(self) -> None:
        """Nothing to release."""

    @property
    def sim(self) -> BatchSim:
        """The underlying batch simulator."""
        return self._core.sim

    @property
    def sims(self) -> list[BatchSim]:
        """The simulators behind the slots, in slot order (here one; :class:`ConcatVecEnv` has several)."""
        return [self._core.sim]

    @property
    def scenario(self) -> Scenario:
        """The scenario as configured (at ``speed_ratio``)."""
        return self._core.scenario

    @property
    def n_worlds(self) -> int:
        """Number of worlds B."""
        return self._core.B

    @property
    def world_ratios(self) -> FloatArray:
        """The speed ratio of each world's current episode (B,)."""
        return self._core.world_ratio.copy()

    @property
    def episodes_started(self) -> int:
        """Episodes started since construction or the last :meth:`seed` (the episode-seed counter)."""
        return self._core.episode_counter

    def skip_episodes(self, count: int) -> None:
        """Continue the episode seeds ``count`` episodes further on (a resumed run does not replay the
        episodes it has trained on)."""
        if int(count) < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        self._core.episode_counter += int(count)

    def _obs(self) -> NDArray[np.float32]:
        raise NotImplementedError

    def _on_reset(self) -> None:
        """Hook after every world restarted (the robot env resets its adversary)."""

    def reset(self) -> NDArray[np.float32]:
        """Start a fresh episode in every world; returns the observations (num_envs, obs_dim)."""
        self._core.reset_all()
        self._on_reset()
        self._needs_reset = False
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        return self._obs()

    def step_async(self, actions: NDArray[np.float32]) -> None:
        """Store the actions (one row per slot, in [-1, 1]) for ``step_wait``."""
        self._actions = np.asarray(actions)

    def _take_actions(self, shape: tuple[int, ...]) -> FloatArray:
        """The stored actions as float64 of ``shape``; errors for a missing reset or non-finite actions."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        a = np.asarray(self._actions, dtype=np.float64).reshape(shape)
        self._actions = None
        if not np.all(np.isfinite(a)):
            raise ValueError("actions contain NaN or inf")
        return a

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Set the base seed; it takes effect at the next :meth:`reset` (as in SB3)."""
        if seed is None:
            return [None] * self.num_envs
        self._core.set_seed(int(seed))
        self._needs_reset = True
        return [int(seed)] * self.num_envs


def finished_info(rules: Rules, sim: BatchSim, b: int, terminal_obs: NDArray[np.float32]) -> dict[str, Any]:
    info: dict[str, Any] = rules.info(sim.state, b)
    info["terminal_observation"] = terminal_obs.copy()
    info["TimeLimit.truncated"] = info["outcome"] == TIMEOUT
    return info
