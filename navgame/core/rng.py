"""Counter-based random numbers: the same (seed, stream, counter) gives the same number, whatever the batch.

The benchmark runs episodes in batches whose composition depends on ``--jobs`` and on what a resumed sweep
still has to do; an episode must not depend on which batch it ran in. A counter-based generator (SplitMix64
over the episode seed and a counter) gives every episode its own stream, vectorized over the batch without a
per-world generator object.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["uniform", "normal", "seed_to_u64"]

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLD = np.uint64(0x9E3779B97F4A7C15)


def _mix(z: NDArray[np.uint64]) -> NDArray[np.uint64]:
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(30))) * _M1
        z = (z ^ (z >> np.uint64(27))) * _M2
        return z ^ (z >> np.uint64(31))


def seed_to_u64(seed: ArrayLike) -> NDArray[np.uint64]:
    """Seeds (any non-negative ints) as uint64 keys."""
    s = np.asarray(seed)
    if s.dtype.kind not in "iu":
        raise TypeError(f"seeds must be integers, got dtype {s.dtype}")
    if np.any(s < 0):
        raise ValueError("seeds must be non-negative")
    return _mix(s.astype(np.uint64) * _GOLD + np.uint64(1))


def uniform(seed: ArrayLike, stream: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Uniform [0, 1) numbers of shape ``seed.shape + shape``; one independent stream per seed."""
    key = seed_to_u64(seed)
    count = int(np.prod(shape)) if shape else 1
    ctr = np.arange(count, dtype=np.uint64).reshape(shape) if shape else np.zeros((), np.uint64)
    with np.errstate(over="ignore"):
        z = key.reshape(key.shape + (1,) * len(shape)) + _mix(np.uint64(stream) * _GOLD + ctr + np.uint64(7))
        z = _mix(z * _GOLD)
    return (z >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def normal(seed: ArrayLike, stream: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Standard normal numbers (Box-Muller over :func:`uniform`), shape ``seed.shape + shape``."""
    u = uniform(seed, stream, (2,) + shape)
    u1 = np.moveaxis(u, np.asarray(seed).ndim, 0)
    r = np.sqrt(-2.0 * np.log1p(-u1[0]))
    return r * np.cos(2.0 * np.pi * u1[1])
