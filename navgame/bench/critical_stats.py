"""Statistics of per-start critical ratios (:mod:`navgame.bench.critical`): the capture curve with its DKW
band, the median threshold with its order-statistic interval, and the comparison with a grid fit.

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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import binom

from navgame.bench.critical import SNAP, CriticalRatios, Status
from navgame.bench.stats import ALWAYS, CROSSED, NEVER, enclose

__all__ = [
    "ThresholdEstimate",
    "capture_curve",
    "dkw_epsilon",
    "median_threshold",
    "order_statistic_ranks",
    "intervals_agree",
]

FloatArray = NDArray[np.float64]


def dkw_epsilon(n: int, alpha: float = 0.05) -> float:
    """Half-width of the Dvoretzky-Kiefer-Wolfowitz-Massart band: ``sqrt(log(2 / alpha) / (2 n))``."""
    return math.sqrt(math.log(2 / alpha) / (2 * n))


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
    eps = dkw_epsilon(n, alpha)
    inside = (r >= cr.lo * (1 - SNAP)) & (r <= cr.hi * (1 + SNAP))
    # snap r to a grid ratio within float noise
    gi = np.clip(np.searchsorted(cr.grid, r), 0, cr.grid.size - 1)
    gj = np.clip(gi - 1, 0, cr.grid.size - 1)
    near = np.where(np.abs(cr.grid[gi] - r) <= np.abs(cr.grid[gj] - r), gi, gj)
    on_grid = np.abs(cr.grid[near] - r) <= SNAP * r
    rr = np.where(on_grid, cr.grid[near], r)
    below = np.clip(np.searchsorted(cr.grid, rr, side="right") - 1, 0, cr.grid.size - 1)

    lower = cr.lower[:, None]
    upper = cr.upper[:, None]
    x = rr[None, :]
    sure = x >= upper * (1 - SNAP)
    possible = ~(x <= lower * (1 + SNAP))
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
    ci_low, ci_high = enclose(thr, ci_low, ci_high)  # holds by the order statistics; exact by construction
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
