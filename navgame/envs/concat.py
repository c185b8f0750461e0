"""Several navgame VecEnvs as one (:class:`ConcatVecEnv`), and the conventional PettingZoo -> SuperSuit -> SB3
recipe for comparison (:func:`supersuit_vec_env`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from navgame.envs.batch import SEED_STRIDE
from navgame.envs.vec import ObstacleVecEnv, RobotVecEnv
from navgame.sim import BatchSim

__all__ = ["ConcatVecEnv", "EPISODE_BLOCK", "supersuit_vec_env"]


EPISODE_BLOCK = 2**28
"""Episodes of one env of a :class:`ConcatVecEnv` before its seeds would reach the next env's."""


class ConcatVecEnv(VecEnv):
    """Several :class:`RobotVecEnv` (or :class:`ObstacleVecEnv`) as one, their slots concatenated in order: e.g.
    one per scenario (with a common ``obstacle_slots``, or ``joint_slots``), so one PPO policy trains on all of
    them in every rollout.

    The envs must share their observation and action spaces. Env ``i``'s episode counter starts at
    ``i * 2**28`` (:data:`EPISODE_BLOCK`; at construction and after :meth:`seed`, which seeds every env with
    ``seed``): distinct episode seeds in every env, within the seed's own range (at most 16 envs); ``skip_episodes``, ``sims`` and ``n`` reach through to the envs.
    Attributes are read from the env that holds the slot.
    """

    def __init__(self, envs: Sequence[RobotVecEnv | ObstacleVecEnv]) -> None:
        if not envs:
            raise ValueError("ConcatVecEnv needs at least one env")
        first = envs[0]
        for e in envs[1:]:
            if e.observation_space != first.observation_space or e.action_space != first.action_space:
                raise ValueError(
                    f"ConcatVecEnv: every env must have the same spaces; got {e.observation_space} / "
                    f"{e.action_space} beside {first.observation_space} / {first.action_space} (robots over "
                    "several scenarios need a common obstacle_slots)"
                )
        if len(envs) * EPISODE_BLOCK > SEED_STRIDE:
            raise ValueError(
                f"ConcatVecEnv takes at most {SEED_STRIDE // EPISODE_BLOCK} envs (their episode seeds would "
                f"reach the next run seed's), got {len(envs)}"
            )
        self.envs = list(envs)
        for i, e in enumerate(self.envs):
            e.skip_episodes(i * EPISODE_BLOCK)
        self._starts = np.cumsum([0] + [e.num_envs for e in self.envs])
        super().__init__(int(self._starts[-1]), first.observation_space, first.action_space)
        self.n = getattr(first, "n", None)

    def _split(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        """``(env, local slots)`` pairs for the requested global slots, in order."""
        slots = (
            range(self.num_envs) if indices is None else [indices] if isinstance(indices, int) else indices
        )
        out: list[tuple[int, list[int]]] = []
        for g in slots:
            if not -self.num_envs <= int(g) < self.num_envs:
                raise IndexError(
                    f"slot {g} out of range: this ConcatVecEnv has slots 0 to {self.num_envs - 1}"
                )
            k = int(g) % self.num_envs
            i = int(np.searchsorted(self._starts, k, side="right")) - 1
            if out and out[-1][0] == i:
                out[-1][1].append(k - int(self._starts[i]))
            else:
                out.append((i, [k - int(self._starts[i])]))
        return out

    def reset(self) -> NDArray[np.float32]:
        """Reset every env; the observations concatenated."""
        obs = [np.asarray(e.reset()) for e in self.envs]
        self.reset_infos = [info for e in self.envs for info in getattr(e, "reset_infos", [{}] * e.num_envs)]
        return np.concatenate(obs)

    def step_async(self, actions: NDArray[np.float32]) -> None:
        """Hand each env its rows of ``actions``."""
        a = np.asarray(actions)
        if a.shape[0] != self.num_envs:
            raise ValueError(f"actions must have {self.num_envs} rows (one per slot), got shape {a.shape}")
        for i, e in enumerate(self.envs):
            e.step_async(a[self._starts[i] : self._starts[i + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; observations, rewards, dones and infos concatenated."""
        parts = [e.step_wait() for e in self.envs]
        infos = [info for p in parts for info in p[3]]
        return (
            np.concatenate([p[0] for p in parts]),
            np.concatenate([p[1] for p in parts]),
            np.concatenate([p[2] for p in parts]),
            infos,
        )

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed every env with ``seed``, env ``i``'s episodes from ``i * EPISODE_BLOCK`` on (at the next
        reset)."""
        if seed is None:
            return [None] * self.num_envs
        out: list[int | None] = []
        for i, e in enumerate(self.envs):
            out += list(e.seed(int(seed)))
            e.skip_episodes(i * EPISODE_BLOCK)
        return out

    def skip_episodes(self, count: int) -> None:
        """Every env continues its episode seeds ``count`` episodes further on (a resumed run)."""
        for e in self.envs:
            e.skip_episodes(count)

    @property
    def sims(self) -> list[BatchSim]:
        """The envs' simulators, in slot order."""
        return [s for e in self.envs for s in e.sims]

    def close(self) -> None:
        for e in self.envs:
            e.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [v for i, loc in self._split(indices) for v in self.envs[i].get_attr(attr_name, loc)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i, loc in self._split(indices):
            self.envs[i].set_attr(attr_name, value, loc)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        return [
            v
            for i, loc in self._split(indices)
            for v in self.envs[i].env_method(method_name, *method_args, indices=loc, **method_kwargs)
        ]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [v for i, loc in self._split(indices) for v in self.envs[i].env_is_wrapped(wrapper_class, loc)]


# ---------------------------------------------------------------------------- SuperSuit path


def supersuit_vec_env(par_env: Any, n_copies: int = 1, seed: int | None = None) -> VecEnv:
    """The conventional recipe: a PettingZoo ``ParallelEnv`` through SuperSuit into an SB3 VecEnv.

    ``ss.pettingzoo_env_to_vec_env_v1`` (one slot per agent, parameter sharing) then
    ``ss.concat_vec_envs_v1(..., n_copies, num_cpus=0, base_class="stable_baselines3")``. The agents must
    share one observation and one action space (pad them first otherwise: ``ss.pad_observations_v0``,
    ``ss.pad_action_space_v0``) and must not leave before the episode ends (``ss.black_death_v3`` otherwise).

    Seeding: SuperSuit's ``ConcatVecEnv`` has no ``seed()``, so ``PPO(..., seed=s)`` and ``VecEnv.seed`` raise
    AttributeError on it. Seed with ``stable_baselines3.common.utils.set_random_seed(s)`` and pass ``seed`` here:
    the copies are reset with ``seed + i`` once, and later (unseeded) resets continue their generators.
    """
    import supersuit as ss  # an optional dependency (the supersuit extra): imported when this recipe is used

    v = ss.pettingzoo_env_to_vec_env_v1(par_env)
    venv = ss.concat_vec_envs_v1(v, int(n_copies), num_cpus=0, base_class="stable_baselines3")
    if seed is not None:
        venv.venv.reset(seed=int(seed))
    return venv
