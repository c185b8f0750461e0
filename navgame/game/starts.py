"""Start distributions: seeded random valid starts, batch-first, each world depending only on its seed."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core import rng
from navgame.core.world import InvalidWorldError, pairwise_gaps
from navgame.sim.params import SimParams

__all__ = ["random_valid_start"]

FloatArray = NDArray[np.float64]


def random_valid_start(
    params: SimParams,
    seeds: ArrayLike,
    *,
    min_start_gap: float | None = None,
    max_rounds: int = 200,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Seeded random valid starts, one per seed: robot (B, n), obstacles (B, m, n), target (B, n).

    Target, obstacles and robot are placed in turn by rejection sampling (uniform in the workspace ball),
    every pair of spheres at least ``params.separation`` apart and the robot at least ``min_start_gap``
    (default ``2 * separation``) from every sphere. Vectorized over the batch; each world depends only on its
    seed.
    """
    p = params
    seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
    B = seeds.shape[0]
    gap = 2 * p.separation if min_start_gap is None else float(min_start_gap)
    orad = np.asarray(p.obstacle_radii, np.float64)
    radii = np.concatenate([[p.target_radius], orad])  # placement order: target, obstacles
    centers = np.full((B, p.m + 1, p.n), np.nan)
    K = 32

    def ball(stream: int, rmax: float) -> FloatArray:
        g = rng.normal(seeds, stream, (K, p.n))
        g /= np.linalg.norm(g, axis=-1, keepdims=True)
        r = rmax * rng.uniform(seeds, stream + 1, (K,)) ** (1.0 / p.n)
        return g * r[..., None]

    for i, r in enumerate(radii):
        todo = np.ones(B, bool)
        for rnd in range(max_rounds):
            cand = ball(1000 * i + 2 * rnd, p.rho0 - r - p.separation)  # (B, K, n)
            ok = np.ones((B, K), bool)
            for q in range(i):
                d = np.linalg.norm(cand - centers[:, q][:, None, :], axis=-1)
                ok &= d >= r + radii[q] + p.separation
            first = np.argmax(ok, axis=1)
            got = ok[np.arange(B), first] & todo
            centers[got, i] = cand[got, first[got]]
            todo &= ~got
            if not todo.any():
                break
        if todo.any():
            raise InvalidWorldError(
                f"could not place sphere {i} in {int(todo.sum())} world(s) after {max_rounds} rounds: the "
                "obstacles are too large or too many for the workspace"
            )
    todo = np.ones(B, bool)
    robot = np.full((B, p.n), np.nan)
    for rnd in range(max_rounds):
        cand = ball(777_000 + 2 * rnd, p.rho0 - gap)
        ok = np.ones((B, K), bool)
        for q in range(p.m + 1):
            d = np.linalg.norm(cand - centers[:, q][:, None, :], axis=-1)
            ok &= d >= radii[q] + gap
        first = np.argmax(ok, axis=1)
        got = ok[np.arange(B), first] & todo
        robot[got] = cand[got, first[got]]
        todo &= ~got
        if not todo.any():
            break
    if todo.any():
        raise InvalidWorldError("could not place the robot in the free space; shrink the obstacles")
    # sanity: the placement respects every pairwise gap
    g, _ = pairwise_gaps(p.rho0, centers[:, 1:], orad, centers[:, 0], p.target_radius)
    assert np.all(g >= p.separation - 1e-12)
    return robot, centers[:, 1:], centers[:, 0]
