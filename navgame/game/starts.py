"""Start distributions: seeded valid starts, batch-first, each world depending only on its seed.

=============================  ==========================================================================
distribution                   what it samples
=============================  ==========================================================================
:class:`CorridorStarts`        the benchmark's games: robot and target in opposite annular sectors of the
                               workspace, the obstacles in a band around the segment between them
                               (``along`` x ``lateral``), all placements uniform, valid by construction
:func:`random_valid_start`     every sphere and the robot uniform in the workspace ball (``random``)
=============================  ==========================================================================

Both place spheres in turn by vectorized rejection sampling (candidates from :mod:`navgame.core.rng` keyed by
the seed): every pair of spheres at least ``separation`` apart, each inside the workspace by ``separation``,
the robot at least ``min_start_gap`` (default ``2 * separation``) from every surface.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core import rng
from navgame.core.world import InvalidWorldError, pairwise_gaps
from navgame.sim.params import SimParams

__all__ = ["Region", "CorridorStarts", "random_valid_start", "SeedBlocks"]

FloatArray = NDArray[np.float64]
_K = 32  # candidates per sphere per round


@dataclass(frozen=True)
class Region:
    """An annular sector of the workspace (lengths in units of rho0, angles in degrees): radius in
    ``[r_min, r_max]``, polar angle within ``half_width`` of ``angle``; sampled uniformly by area."""

    r_min: float
    r_max: float
    angle: float = 0.0
    half_width: float = 180.0

    def __post_init__(self) -> None:
        if not (0 <= self.r_min <= self.r_max < 1) or not (0 < self.half_width <= 180):
            raise ValueError(f"bad Region {self}: need 0 <= r_min <= r_max < 1 and 0 < half_width <= 180")

    def sample(self, seeds: NDArray[np.int64], stream: int, rho0: float) -> FloatArray:
        """(B, K, 2) candidate points."""
        u = rng.uniform(seeds, stream, (2, _K))
        r = np.sqrt(self.r_min**2 + u[:, 0] * (self.r_max**2 - self.r_min**2))
        a = np.deg2rad(self.angle + self.half_width * (2 * u[:, 1] - 1))
        return rho0 * np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)

    def describe(self) -> str:
        """``r in [0.55, 0.85] rho0, angle -90 +- 40 deg``."""
        return f"r in [{self.r_min:g}, {self.r_max:g}] rho0, angle {self.angle:g} +- {self.half_width:g} deg"


def _place(
    seeds: NDArray[np.int64],
    cand: Callable[[int], FloatArray],
    ok: Callable[[FloatArray], NDArray[np.bool_]],
    max_rounds: int,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Per world, the first acceptable candidate of the first round that has one (B, 2), and which worlds got
    one (NaN rows for the others)."""
    B = seeds.shape[0]
    out = np.full((B, 2), np.nan)
    todo = np.ones(B, bool)
    for rnd in range(max_rounds):
        c = cand(rnd)
        good = ok(c)
        first = np.argmax(good, axis=1)
        got = good[np.arange(B), first] & todo
        out[got] = c[got, first[got]]
        todo &= ~got
        if not todo.any():
            break
    return out, ~todo


@dataclass(frozen=True)
class CorridorStarts:
    """Robot in ``robot``, target in ``target`` (:class:`Region` s), obstacles in the band between them.

    Obstacle centers are uniform over the band of points ``x + s (x_T - x) + l e_perp`` with ``s`` in
    ``along`` (fractions of the way from robot to target) and ``|l| <= lateral`` (rho0), placed in turn and
    rejected if they would come within ``separation`` of a placed sphere or the boundary, or within
    ``min_start_gap`` (rho0; default ``2 * separation``) of the robot. 2-D worlds.
    """

    robot: Region
    target: Region
    along: tuple[float, float] = (0.25, 0.75)
    lateral: float = 0.25
    min_start_gap: float | None = None
    max_rounds: int = 64
    max_attempts: int = 32
    """A world whose obstacles do not fit the band (robot and target drawn close together) is drawn again,
    robot and target included, from the next independent streams of its seed."""

    def describe(self) -> str:
        """One line for the docs."""
        return (
            f"robot {self.robot.describe()}; target {self.target.describe()}; obstacles uniform in the band "
            f"{self.along[0]:g}-{self.along[1]:g} of the way from robot to target, within {self.lateral:g} "
            "rho0 of the segment"
        )

    def sample(self, params: SimParams, seeds: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Robot (B, 2), obstacles (B, m, 2), target (B, 2); valid by construction."""
        if params.n != 2:
            raise ValueError("CorridorStarts places 2-D worlds; use random_valid_start for n = 3")
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        B = seeds.shape[0]
        robot, obst, target = (
            np.full((B, 2), np.nan),
            np.full((B, params.m, 2), np.nan),
            np.full((B, 2), np.nan),
        )
        todo = np.ones(B, bool)
        for attempt in range(self.max_attempts):
            idx = np.flatnonzero(todo)
            r, o, t, ok = self._attempt(params, seeds[idx], attempt)
            got = idx[ok]
            robot[got], obst[got], target[got] = r[ok], o[ok], t[ok]
            todo[got] = False
            if not todo.any():
                return robot, obst, target
        raise InvalidWorldError(
            f"could not place a start in {int(todo.sum())} world(s) after {self.max_attempts} attempts: the start "
            "distribution's regions are too small for the spheres; widen them"
        )

    def _attempt(
        self, p: SimParams, seeds: NDArray[np.int64], attempt: int
    ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
        """One draw of every world's start; ``ok`` marks the worlds whose spheres all fit."""
        B = seeds.shape[0]
        base = 100_000 * attempt
        gap = 2 * p.separation if self.min_start_gap is None else float(self.min_start_gap) * p.rho0
        orad = np.asarray(p.obstacle_radii, np.float64)
        r_t, sep, n_rounds = p.target_radius, p.separation, self.max_rounds

        def target_ok(c: FloatArray) -> NDArray[np.bool_]:
            return np.asarray(np.linalg.norm(c, axis=-1) <= p.rho0 - r_t - sep)

        target, ok = _place(
            seeds, lambda rnd: self.target.sample(seeds, base + 100 + rnd, p.rho0), target_ok, n_rounds
        )

        def robot_ok(c: FloatArray) -> NDArray[np.bool_]:
            good = np.linalg.norm(c, axis=-1) <= p.rho0 - gap
            return np.asarray(good & (np.linalg.norm(c - target[:, None], axis=-1) >= r_t + gap))

        robot, got = _place(
            seeds, lambda rnd: self.robot.sample(seeds, base + 2000 + rnd, p.rho0), robot_ok, n_rounds
        )
        ok &= got
        d = target - robot
        e = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
        perp = np.stack([-e[:, 1], e[:, 0]], axis=-1)
        obst = np.full((B, p.m, 2), np.nan)
        for j in range(p.m):

            def cand(rnd: int, j: int = j) -> FloatArray:
                u = rng.uniform(seeds, base + 5000 + 1000 * j + rnd, (2, _K))
                s = self.along[0] + (self.along[1] - self.along[0]) * u[:, 0]
                lat = self.lateral * p.rho0 * (2 * u[:, 1] - 1)
                return np.asarray(robot[:, None] + s[..., None] * d[:, None] + lat[..., None] * perp[:, None])

            def fits(c: FloatArray, j: int = j) -> NDArray[np.bool_]:
                good = np.linalg.norm(c, axis=-1) <= p.rho0 - orad[j] - sep
                good &= np.linalg.norm(c - target[:, None], axis=-1) >= orad[j] + r_t + sep
                good &= np.linalg.norm(c - robot[:, None], axis=-1) >= orad[j] + gap
                for q in range(j):
                    good &= np.linalg.norm(c - obst[:, q][:, None], axis=-1) >= orad[j] + orad[q] + sep
                return np.asarray(good)

            obst[:, j], got = _place(seeds, cand, fits, n_rounds)
            ok &= got
        return robot, obst, target, ok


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


Start = tuple[FloatArray, FloatArray, FloatArray]


class SeedBlocks:
    """``sample(seeds)`` (robot, obstacles, target) for runs of consecutive seeds: a run that continues the
    previous one (a ``reset(seed=episode)`` loop, a VecEnv's episode seeds) is served from a block of the
    next ``block`` seeds sampled in one vectorized call, which costs about what a few single starts do. A
    world's start depends only on its seed, so a block gives each seed the start it gets alone."""

    def __init__(self, sample: Callable[[NDArray[np.int64]], Start], block: int = 32) -> None:
        self.sample = sample
        self.block = int(block)
        self._lo = 0
        self._held: Start | None = None
        self._next = -1
        self._unplaceable = -(2**63)

    def __call__(self, seed: int) -> Start:
        """One world's start, arrays of batch size 1."""
        return self.run(np.array([seed], np.int64))

    def run(self, seeds: NDArray[np.int64]) -> Start:
        """The starts of ``seeds``, consecutive integers (``seeds[0] + arange(k)``); copies."""
        k = int(seeds.shape[0])
        if k == 0:
            return self.sample(seeds)
        lo = int(seeds[0])
        if not np.array_equal(seeds, lo + np.arange(k)):
            raise ValueError(f"SeedBlocks.run takes consecutive seeds, got {seeds}")
        held = self._held
        fits = held is not None and self._lo <= lo and lo + k <= self._lo + held[0].shape[0]
        if not fits and lo == self._next and self._unplaceable <= lo < 2**62:
            end = lo + max(k, self.block)
            try:
                held = self.sample(np.arange(lo, end, dtype=np.int64))
            except ValueError:  # a seed of the block cannot be placed: left to the episode that needs it
                self._unplaceable, held = end, None  # and no block tried again before the block's end
            else:
                self._lo, self._held, fits = lo, held, True
        self._next = lo + k
        if not fits or held is None:
            return self.sample(seeds)
        i = lo - self._lo
        return held[0][i : i + k].copy(), held[1][i : i + k].copy(), held[2][i : i + k].copy()
