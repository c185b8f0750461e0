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

Capture curve (:func:`capture_curve`)
    The fraction of starts captured at each ratio, with the Dvoretzky-Kiefer-Wolfowitz-Massart simultaneous
    band ``epsilon = sqrt(log(2 / alpha) / (2 N))`` widened by the bisection brackets (see the function).

Median threshold (:func:`median_threshold`)
    The sample median of ``r*`` with the distribution-free order-statistic interval
    ``[r*_(j), r*_(N+1-j)]``, ``j`` from the Binomial(N, 1/2) distribution, widened to the brackets
    ``[lower_(j), upper_(N+1-j)]``; censored values sort at the ends.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.bench.stats import ALWAYS, CROSSED, NEVER

__all__ = [
    "Status",
    "CriticalRatios",
    "ThresholdEstimate",
    "RunFn",
    "bisect_critical_ratios",
    "log_grid",
    "capture_curve",
    "median_threshold",
    "order_statistic_ranks",
    "grid_counts",
    "intervals_agree",
    "CROSSED",
    "ALWAYS",
    "NEVER",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

RunFn = Callable[[IntArray, FloatArray], ArrayLike]
"""``run(seeds (K,) int64, ratios (K,) float64) -> captured (K,) bool``: K episodes, one batch."""


_SNAP = 1e-9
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
    """``probes`` ratios log-spaced from ``lo`` to ``hi``, with both ends exactly ``lo`` and ``hi``."""
    g = np.exp(np.linspace(math.log(lo), math.log(hi), probes))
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


# ------------------------------------------------------------------------------------------ capture curve


def capture_curve(
    cr: CriticalRatios, ratios: ArrayLike, alpha: float = 0.05
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Empirical capture curve ``P(capture | r)`` with a simultaneous ``1 - alpha`` band.

    Parameters
    ----------
    cr : CriticalRatios
        From :func:`bisect_critical_ratios`.
    ratios : array of float
        Where to evaluate the curve (any shape).
    alpha : float
        One minus the simultaneous confidence level.

    Returns
    -------
    p, low, high : arrays shaped like ``ratios``
        ``p`` is the fraction of the N starts captured at ``r``; ``[low, high]`` the band. All three are NaN
        for ``r`` outside ``[lo, hi]`` (below ``lo`` the left-censored starts are not known to capture,
        above ``hi`` the right-censored ones are not known to fail).

    Notes
    -----
    Per start, at a ratio ``r`` in ``[lo, hi]``:

    * monotone (``RESOLVED``, ``ALWAYS``, ``NEVER``): captured if ``r >= upper``, not captured if
      ``r <= lower``; inside the bracket (only possible for ``RESOLVED``, width ``<= rtol``) ``p`` counts it
      as captured iff ``r > estimate``. So an ``ALWAYS`` start counts as captured at every ``r >= lo`` and a
      ``NEVER`` start as failing at every ``r <= hi``.
    * ``NONMONOTONE``: its grid outcome at a grid ratio; between grid ratios, the outcome at the grid ratio
      just below ``r`` (for ``p``; the band treats it as unknown there).

    Since no grid ratio lies strictly inside a bracket, ``p`` at a grid ratio is exactly the fraction of
    starts that captured there. The band is ``[p_sure - eps, p_possible + eps]`` clipped to ``[0, 1]``,
    with ``p_sure`` (``p_possible``) counting the starts certainly (possibly) captured at ``r`` and the
    DKW-Massart ``eps = sqrt(log(2 / alpha) / (2 N))``: a simultaneous band over all ``r`` for the CDF of
    ``r*`` when the starts are monotone. With non-monotone starts it is only approximate (their capture
    sets are not nested in ``r``); their number is reported by :meth:`CriticalRatios.count`.
    """
    if not (0 < alpha < 1):
        raise ValueError("alpha must be in (0, 1)")
    r_in = np.asarray(ratios, dtype=np.float64)
    r = r_in.ravel()
    n = cr.n
    eps = math.sqrt(math.log(2 / alpha) / (2 * n))
    inside = (r >= cr.lo * (1 - _SNAP)) & (r <= cr.hi * (1 + _SNAP))
    # snap r to a grid ratio within float noise
    gi = np.clip(np.searchsorted(cr.grid, r), 0, cr.grid.size - 1)
    gj = np.clip(gi - 1, 0, cr.grid.size - 1)
    near = np.where(np.abs(cr.grid[gi] - r) <= np.abs(cr.grid[gj] - r), gi, gj)
    on_grid = np.abs(cr.grid[near] - r) <= _SNAP * r
    rr = np.where(on_grid, cr.grid[near], r)
    below = np.clip(np.searchsorted(cr.grid, rr, side="right") - 1, 0, cr.grid.size - 1)

    lower = cr.lower[:, None]
    upper = cr.upper[:, None]
    x = rr[None, :]
    sure = x >= upper * (1 - _SNAP)
    possible = ~(x <= lower * (1 + _SNAP))
    with np.errstate(invalid="ignore"):
        point = sure | (possible & (x > cr.estimate[:, None]))
    nm = cr.status == Status.NONMONOTONE
    if nm.any():
        g = cr.grid_captured[nm][:, below]  # (n_nm, R): outcome at the grid ratio at or below r
        point[nm] = g
        sure[nm] = g & on_grid[None, :]
        possible[nm] = g | ~on_grid[None, :]
    p = point.mean(axis=0)
    low = np.clip(sure.mean(axis=0) - eps, 0.0, 1.0)
    high = np.clip(possible.mean(axis=0) + eps, 0.0, 1.0)
    p = np.where(inside, p, np.nan)
    low = np.where(inside, low, np.nan)
    high = np.where(inside, high, np.nan)
    return p.reshape(r_in.shape), low.reshape(r_in.shape), high.reshape(r_in.shape)


def grid_counts(cr: CriticalRatios) -> tuple[FloatArray, IntArray, IntArray]:
    """``(ratios, captures, episodes)`` per grid ratio, from the probe grid of the same starts.

    Feed to a grid logistic fit (e.g. ``navgame.bench.stats.fit_threshold``) at no extra episode cost, then
    compare with :func:`intervals_agree`.
    """
    k = cr.grid_captured.sum(axis=0).astype(np.int64)
    return cr.grid.copy(), k, np.full(cr.grid.size, cr.n, dtype=np.int64)


# ------------------------------------------------------------------------------------------ median


@dataclass(frozen=True)
class ThresholdEstimate:
    """Result of :func:`median_threshold`.

    Attributes
    ----------
    status : str
        ``"crossed"``; ``"always captures"`` when the median critical ratio is left-censored (more than half
        the starts capture at ``lo``: threshold ``< ratio_min``); ``"never captures"`` when it is
        right-censored (threshold ``>= ratio_max``).
    threshold : float
        The sample median critical ratio (geometric mean of its bracket); NaN unless crossed.
    ci_low, ci_high : float
        Distribution-free interval ``[lower_(j), upper_(k)]`` (``0`` / ``inf`` where it extends beyond the
        range), with coverage at least ``level`` for the population median of ``r*``; given in every status.
    bracket_low, bracket_high : float
        The bracket of the median-rank critical ratio (the bisection tolerance of ``threshold``).
    coverage : float
        The exact binomial coverage ``1 - 2 P(B <= j - 1)`` of the order-statistic interval (1 if unbounded).
    level : float
        The requested level ``1 - alpha``.
    ratio_min, ratio_max : float
        The bisection range ``lo``, ``hi``.
    n, n_always, n_never, n_nonmonotone : int
        Starts in total and per censoring / non-monotone status.
    episodes : int
        Episodes spent by the bisection.
    note : str
        Special cases in words.
    """

    status: str
    threshold: float
    ci_low: float
    ci_high: float
    bracket_low: float
    bracket_high: float
    coverage: float
    level: float
    ratio_min: float
    ratio_max: float
    n: int
    n_always: int
    n_never: int
    n_nonmonotone: int
    episodes: int
    note: str


def order_statistic_ranks(n: int, alpha: float = 0.05) -> tuple[int, int, float]:
    """1-based ranks ``(j, k)`` of the distribution-free median interval ``[X_(j), X_(k)]`` and its coverage.

    ``j`` is the largest rank with ``P(B <= j - 1) <= alpha / 2`` for ``B ~ Binomial(n, 1/2)``, and
    ``k = n + 1 - j``; then ``P(X_(j) <= m <= X_(k)) >= 1 - 2 P(B <= j - 1) >= 1 - alpha`` for the median
    ``m`` of any distribution. ``j = 0`` (``n`` too small) means the interval is unbounded (coverage 1).
    """
    from scipy.stats import binom

    if n < 1:
        raise ValueError("need at least one value")
    cdf = binom.cdf(np.arange(n + 1), n, 0.5)
    j = int(np.count_nonzero(cdf <= alpha / 2 * (1 + 1e-12)))
    j = min(j, (n + 1) // 2)
    cov = 1.0 - 2.0 * float(cdf[j - 1]) if j >= 1 else 1.0
    return j, n + 1 - j, cov


def median_threshold(cr: CriticalRatios, alpha: float = 0.05) -> ThresholdEstimate:
    """Median critical ratio with a distribution-free order-statistic interval.

    Parameters
    ----------
    cr : CriticalRatios
        From :func:`bisect_critical_ratios`.
    alpha : float
        One minus the confidence level.

    Returns
    -------
    ThresholdEstimate

    Notes
    -----
    The sample median is the order statistic of rank ``m = ceil(N / 2)`` (the ``inverted_cdf`` quantile,
    as in navgame.bench.stats): the smallest ``r*`` at which the empirical capture curve reaches 50 %. Each start
    contributes its bracket ``[lower, upper]`` (``lower = 0`` when left-censored, ``upper = inf`` when
    right-censored, so censored values sort at the ends; non-monotone starts use the bracket rule of the
    module docstring). As ``lower_i <= r*_i <= upper_i`` for every start, the order statistics satisfy
    ``lower_(i) <= r*_(i) <= upper_(i)``, so ``[lower_(j), upper_(k)]`` contains ``[r*_(j), r*_(k)]``: the
    binomial coverage holds with the bisection tolerance included. The point estimate is the ``m``-th
    smallest geometric-mean estimate (censored ones sorted at 0 / inf); when at least ``m`` starts are
    left-censored the status is ``"always captures"`` (median ``< lo``), when more than ``N - m`` are
    right-censored ``"never captures"`` (median ``>= hi``).
    """
    if not (0 < alpha < 1):
        raise ValueError("alpha must be in (0, 1)")
    n = cr.n
    lo_s = np.sort(cr.lower)
    up_s = np.sort(cr.upper)
    est = np.where(cr.lower == 0, 0.0, np.where(np.isinf(cr.upper), np.inf, cr.estimate))
    est_s = np.sort(est)
    m = (n + 1) // 2  # ceil(n / 2), 1-based
    j, k, cov = order_statistic_ranks(n, alpha)
    ci_low = float(lo_s[j - 1]) if j >= 1 else 0.0
    ci_high = float(up_s[k - 1]) if j >= 1 else math.inf
    med = float(est_s[m - 1])
    b_lo, b_hi = float(lo_s[m - 1]), float(up_s[m - 1])
    n_al, n_nv = cr.count(Status.ALWAYS), cr.count(Status.NEVER)
    n_nm = cr.n_nonmonotone
    notes = []
    if med == 0.0:
        status, thr = ALWAYS, math.nan
        notes.append(f"median start captures at every ratio: threshold < {cr.lo:g}")
    elif math.isinf(med):
        status, thr = NEVER, math.nan
        notes.append(f"median start never captures: threshold >= {cr.hi:g}")
    else:
        status, thr = CROSSED, med
    if j == 0:
        notes.append(f"too few starts ({n}) for a {1 - alpha:.0%} order-statistic interval: unbounded")
    elif ci_low == 0.0 or math.isinf(ci_high):
        notes.append("CI extends beyond the bisection range")
    if n_nm:
        notes.append(
            f"{n_nm} non-monotone start(s) taken at the ratio above which they always captured "
            f"(the median may move by up to {n_nm} rank(s) under another convention)"
        )
    return ThresholdEstimate(
        status, thr, ci_low, ci_high, b_lo, b_hi, cov, 1 - alpha, cr.lo, cr.hi,
        n, n_al, n_nv, n_nm, cr.episodes, "; ".join(notes),
    )  # fmt: skip


# ------------------------------------------------------------------------------------------ comparison


def _as_interval(x: Any) -> tuple[float, float]:
    """``(low, high)`` of a tuple or of a threshold result (``ThresholdEstimate`` or navgame ``ThresholdFit``)."""
    if isinstance(x, tuple | list | np.ndarray):
        if len(x) != 2:
            raise ValueError("an interval is a (low, high) pair")
        low, high = float(x[0]), float(x[1])
    else:
        status = getattr(x, "status", CROSSED)
        low, high = float(x.ci_low), float(x.ci_high)
        # a not-reached threshold without an interval: the open side beyond the range
        if status == ALWAYS and math.isnan(low + high):
            low, high = 0.0, float(x.ratio_min)
        elif status == NEVER and math.isnan(low + high):
            low, high = float(x.ratio_max), math.inf
    if math.isnan(low) or math.isnan(high):
        raise ValueError("interval has NaN bounds (e.g. a fit without bootstrap)")
    if low > high:
        raise ValueError(f"interval low {low} > high {high}")
    return low, high


def intervals_agree(a: Any, b: Any) -> bool:
    """Whether two threshold intervals overlap (closed intervals).

    ``a`` and ``b`` are ``(low, high)`` pairs or threshold results with ``ci_low``/``ci_high`` (a
    :class:`ThresholdEstimate`, or a ``navgame.bench.stats.ThresholdFit`` from a grid logistic fit, e.g. on
    :func:`grid_counts` of the same starts). A not-reached result without an interval stands for
    ``(0, ratio_min)`` ("always captures") or ``(ratio_max, inf)`` ("never captures").
    """
    al, ah = _as_interval(a)
    bl, bh = _as_interval(b)
    return max(al, bl) <= min(ah, bh)
