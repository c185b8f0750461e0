"""Spaces of navgame's environments.

:class:`LazySeedBox` is gymnasium's ``Box`` whose ``seed(int)`` makes its generator when it is first used. A
PettingZoo ``reset(seed=...)`` seeds every agent's action and observation space, and a numpy Generator costs
about 20 us to make: on fig4 (about 80 steps an episode, 4 agents) that was 8 % of an episode, for samples most
training loops never draw. The samples are those of a Box seeded at once.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

__all__ = ["LazySeedBox"]


class LazySeedBox(gymnasium.spaces.Box):
    """``gymnasium.spaces.Box`` with its generator made from ``seed(s)`` when first needed (see the module)."""

    _pending: int | None = None

    def seed(self, seed: Any = None) -> Any:
        """Record a non-negative integer seed for the first use; any other value seeds as ``Box`` does."""
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed >= 0:
            self._pending, self._np_random = int(seed), None  # type: ignore[assignment]
            return int(seed)
        self._pending = None
        return super().seed(seed)

    @property
    def np_random(self) -> np.random.Generator:
        """The generator, made from the recorded seed on first use."""
        if self._np_random is None and self._pending is not None:
            seed, self._pending = self._pending, None
            super().seed(seed)
        return super().np_random
