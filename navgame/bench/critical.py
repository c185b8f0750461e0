"""Per-start critical speed ratios: batched bisection, the capture curve and the median threshold.

Critical ratio
    An episode is determined by its start seed ``s`` and the speed ratio ``r``. For a *monotone* start there
    is a critical ratio ``r*(s)`` with capture for ``r > r*`` and no capture for ``r <= r*``. Over the start
    distribution the capture curve ``P(capture | r) = P(r* < r)`` is the CDF of ``r*`` (left limit), and the
    capture-failure threshold (where the curve crosses 50 %) is the median of ``r*``.

Bisection (:func:`bisect_critical_ratios`)
    Every start is first run on a fixed log grid of ``probes`` ratios from ``lo`` to ``hi`` (both included),
    in one batched ``run`` call. Starts that capture at ``lo`` are left-censored (``ALWAYS``: ``r* < lo``),
    starts that fail at ``hi`` are right-censored (``NEVER``: ``r* >= hi``). The others are bisected on
    ``log r``, all of them at once: one ``run`` call per round evaluates every unresolved start at the
    geometric midpoint of its bracket, until ``upper / lower <= 1 + rtol``. Each start then has a bracket
    ``lower <= r* < upper`` whose ends are ratios that were actually run (a failure and a capture).

    Bracket rule, for every start and over *all* its evaluations (grid and bisection)::

        lower = the largest ratio at which it failed         (0 if it never failed: left-censored)
        upper = the smallest ratio above lower where it captured   (inf if none: right-censored)

    For a monotone start this is exactly the bisection bracket (or ``(0, lo]`` / ``[hi, inf)``).
    A start is ``NONMONOTONE`` when its evaluations are not a step function: it captured at some ratio at or
    below a ratio where it failed (e.g. it captures only inside a window of ``r``). Its bracket keeps the rule
    above, i.e. its critical ratio is taken as the ratio *above which every evaluation captured*. This is the
    conservative choice: it never understates the speed needed for reliable capture, it coincides with
    ``r*`` for monotone starts, and a start failing at ``hi`` stays right-censored. In the capture curve the
    non-monotone starts are instead "resolved on the grid": their grid outcomes are used as they are.

The capture curve, the median threshold and the comparison with a grid fit are
:mod:`navgame.bench.critical_stats`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.bench.stats import ALWAYS, CROSSED, NEVER

__all__ = [
    "Status",
    "CriticalRatios",
    "RunFn",
    "bisect_critical_ratios",
    "log_grid",
    "grid_counts",
    "SNAP",
    "CROSSED",
    "ALWAYS",
    "NEVER",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

RunFn = Callable[[IntArray, FloatArray], ArrayLike]
"""``run(seeds (K,) int64, ratios (K,) float64) -> captured (K,) bool``: K episodes, one batch."""


SNAP = 1e-9
"""Relative distance within which a requested ratio is taken to be a grid or bracket ratio (float noise)."""


class Status(IntEnum):
    """Per-start outcome of the bisection.

    ``RESOLVED``: ``lower <= r* < upper`` with ``upper / lower <= 1 + rtol``. ``ALWAYS``: captured at ``lo``
    (``r* < lo``, left-censored). ``NEVER``: failed at ``hi`` (``r* >= hi``, right-censored).
    ``NONMONOTONE``: the evaluations are not a step function in ``r`` (a capture at or below a failure).
    """

    RESOLVED = 0
    ALWAYS = 1
    NEVER = 2
    NONMONOTONE = 3


@dataclass(frozen=True)
class CriticalRatios:
    """Result of :func:`bisect_critical_ratios` (N starts, P grid ratios).

    Attributes
    ----------
    seeds : (N,) int64
        The start seeds, in the order given.
    lower, upper : (N,) float64
        The bracket ``lower <= r* < upper`` by the bracket rule of the module docstring: ``lower = 0`` for
        a left-censored start, ``upper = inf`` for a right-censored one.
    estimate : (N,) float64
        ``sqrt(lower * upper)``, the geometric mean of the bracket; NaN where the bracket is censored.
    status : (N,) int8
        :class:`Status` codes.
    grid : (P,) float64
        The probe ratios, log-spaced from ``lo`` to ``hi`` inclusive.
    grid_captured : (N, P) bool
        The outcome of every start at every probe ratio.
    lo, hi, rtol : float
        The bisection range and relative tolerance.
    episodes : int
        Total number of episodes run (sum of the batch sizes of all ``run`` calls).
    calls : int
        Number of ``run`` calls (1 for the grid, plus one per bisection round).
    """

    seeds: IntArray
    lower: FloatArray
    upper: FloatArray
    estimate: FloatArray
    status: NDArray[np.int8]
    grid: FloatArray
    grid_captured: BoolArray
    lo: float
    hi: float
    rtol: float
    episodes: int
    calls: int

    @property
    def n(self) -> int:
        """Number of starts."""
        return int(self.seeds.size)

    def count(self, status: Status) -> int:
        """Number of starts with the given :class:`Status`."""
        return int(np.count_nonzero(self.status == status))

    @property
    def n_nonmonotone(self) -> int:
        """Number of non-monotone starts."""
        return self.count(Status.NONMONOTONE)

    def counts(self) -> dict[str, int]:
        """``{status name: count}`` for all four statuses."""
        return {s.name: self.count(s) for s in Status}


def log_grid(lo: float, hi: float, probes: int) -> FloatArray:
    """``probes`` ratios log-spaced from ``lo`` to ``hi``, with both ends exactly ``lo`` and ``hi``; the
    inner ratios are rounded to 12 significant digits, so that round ratios come out exact (``1.0``, not
    ``0.9999999999999998``) and the tables name them as a person would."""
    g = np.exp(np.linspace(math.log(lo), math.log(hi), probes))
    g = np.array([float(f"{x:.12g}") for x in g])
    g[0], g[-1] = lo, hi
    return g


def _call(run: RunFn, seeds: IntArray, ratios: FloatArray) -> BoolArray:
    out = np.asarray(run(seeds, ratios))
    if out.shape != seeds.shape:
        raise ValueError(f"run returned shape {out.shape} for a batch of {seeds.shape[0]} episodes")
    if out.dtype != np.bool_:
        if not np.all((out == 0) | (out == 1)):
            raise ValueError("run must return booleans (captured or not)")
        out = out.astype(np.bool_)
    return out


def bisect_critical_ratios(
    run: RunFn,
    seeds: ArrayLike,
    lo: float,
    hi: float,
    rtol: float = 0.01,
    probes: int = 8,
    *,
    grid_bracket: bool = False,
) -> CriticalRatios:
    """Critical ratio of every start by batched bisection in ``log r``, with a non-monotonicity check.

    Parameters
    ----------
    run : callable
        ``run(seeds, ratios) -> captured``: runs ``K`` episodes at once, start ``seeds[i]`` (int64) at speed
        ratio ``ratios[i]`` (float64), and returns ``K`` booleans (captured or not). Must be deterministic
        in ``(seed, ratio)``.
    seeds : (N,) array of int
        The start seeds.
    lo, hi : float
        The ratio range, ``0 < lo < hi``.
    rtol : float
        Relative tolerance: bisection stops when ``upper / lower <= 1 + rtol``.
    probes : int
        Number of grid ratios (log-spaced, ``lo`` and ``hi`` included, at least 2). Every start is run on
        the whole grid in the first ``run`` call; the grid gives the censoring (outcomes at ``lo``, ``hi``),
        the non-monotonicity check and exact capture-curve values at the grid ratios.
    grid_bracket : bool
        If True, start each bisection from the grid step where the start first captures instead of from
        ``[lo, hi]``: ``log2(probes - 1)`` fewer rounds (and episodes per start), at the price of a check
        that can only see non-monotonicity across grid steps. Default False (bisection independent of the
        grid, so the grid is a genuine cross-check of it).

    Returns
    -------
    CriticalRatios
        Brackets, estimates, statuses, grid outcomes and the cost. The number of ``run`` calls is
        ``1 + ceil(log2(log(hi / lo) / log(1 + rtol)))`` (fewer ``log2(probes - 1)`` with
        ``grid_bracket``), or 1 if no start needs bisection.

    Notes
    -----
    A start is ``NONMONOTONE`` if, over all its evaluations, the smallest ratio where it captured is at or
    below the largest ratio where it failed. Bisection alone never sees this (it only keeps a failure below
    a capture); the grid outcomes do, whenever they contradict the final bracket (a grid capture at or
    below ``lower`` or a grid failure at or above ``upper``) or are not a step function themselves.
    """
    s = np.asarray(seeds)
    if s.ndim != 1 or s.size == 0:
        raise ValueError("seeds must be a non-empty 1-D array")
    if not np.issubdtype(s.dtype, np.integer):
        raise ValueError("seeds must be integers")
    s = s.astype(np.int64)
    lo, hi, rtol = float(lo), float(hi), float(rtol)
    if not (0 < lo < hi < math.inf):
        raise ValueError("need 0 < lo < hi < inf")
    if not (rtol > 0):
        raise ValueError("rtol must be positive")
    if probes < 2:
        raise ValueError("probes must be at least 2 (the grid includes lo and hi)")
    n = s.size
    grid = log_grid(lo, hi, probes)
    calls = 0
    episodes = 0

    # round 0: every start on the whole grid, one batch
    gs = np.repeat(s, probes)
    gr = np.tile(grid, n)
    gcap = _call(run, gs, gr).reshape(n, probes)
    calls += 1
    episodes += gs.size
    # all evaluations as (start index, ratio, captured), for the bracket rule
    ev_i = [np.repeat(np.arange(n), probes)]
    ev_r = [gr]
    ev_c = [gcap.ravel()]

    todo = ~gcap[:, 0] & gcap[:, -1]  # fails at lo, captures at hi: bisect
    idx = np.flatnonzero(todo)
    lb = np.full(idx.size, lo)
    ub = np.full(idx.size, hi)
    if grid_bracket and idx.size:
        first = np.argmax(gcap[idx], axis=1)  # >= 1 since column 0 fails
        lb, ub = grid[first - 1].copy(), grid[first].copy()
    tol = math.log1p(rtol)
    while idx.size:
        act = np.log(ub / lb) > tol * (1 + 1e-12)
        if not act.any():
            break
        a = np.flatnonzero(act)
        mid = np.sqrt(lb[a] * ub[a])
        cap = _call(run, s[idx[a]], mid)
        calls += 1
        episodes += a.size
        ev_i.append(idx[a])
        ev_r.append(mid)
        ev_c.append(cap)
        ub[a] = np.where(cap, mid, ub[a])
        lb[a] = np.where(cap, lb[a], mid)

    ei = np.concatenate(ev_i)
    er = np.concatenate(ev_r)
    ec = np.concatenate(ev_c)
    lower = np.zeros(n)
    np.maximum.at(lower, ei[~ec], er[~ec])
    cmin = np.full(n, np.inf)
    np.minimum.at(cmin, ei[ec], er[ec])
    upper = np.full(n, np.inf)
    above = ec & (er > lower[ei])
    np.minimum.at(upper, ei[above], er[above])
    nonmono = cmin <= lower  # a capture at or below a failure (lower = 0 when no failure: never true)

    status = np.full(n, Status.RESOLVED, dtype=np.int8)
    status[lower == 0] = Status.ALWAYS
    status[np.isinf(upper)] = Status.NEVER
    status[nonmono] = Status.NONMONOTONE
    with np.errstate(invalid="ignore"):
        est = np.sqrt(lower * upper)
    est[(lower == 0) | np.isinf(upper)] = np.nan
    return CriticalRatios(s, lower, upper, est, status, grid, gcap, lo, hi, rtol, episodes, calls)


def grid_counts(cr: CriticalRatios) -> tuple[FloatArray, IntArray, IntArray]:
    """``(ratios, captures, episodes)`` per grid ratio, from the probe grid of the same starts.

    Feed to a grid logistic fit (e.g. ``navgame.bench.stats.fit_threshold``) at no extra episode cost, then
    compare with :func:`intervals_agree`.
    """
    k = cr.grid_captured.sum(axis=0).astype(np.int64)
    return cr.grid.copy(), k, np.full(cr.grid.size, cr.n, dtype=np.int64)
