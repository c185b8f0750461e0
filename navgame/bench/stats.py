"""Statistics of the benchmark: Wilson intervals, the capture-failure threshold and its bootstrap interval.

Wilson score interval
    For ``k`` successes in ``n`` trials and ``z`` the normal quantile (1.96 for 95 %), the interval is
    ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = k/n``. Unlike the normal
    (Wald) interval it stays inside [0, 1] and is not degenerate at ``k = 0`` or ``k = n``.

Capture-failure threshold
    The speed ratio ``r*`` at which the capture probability crosses 50 %. The capture indicator of every
    episode is fitted by maximum likelihood with a logistic model in ``log r``::

        P(capture | r) = 1 / (1 + exp(-(a + b (log r - c))))         c = mean log ratio of the sweep

    so ``r* = exp(c - a / b)``. A weak Gaussian prior on the slope, ``b ~ N(0, SLOPE_PRIOR_SD^2)``, keeps the
    estimate finite when the sweep separates the outcomes perfectly (every episode below some ratio fails,
    every one above captures); it is negligible otherwise. The point estimate is found with
    :func:`scipy.optimize.minimize` (Newton-CG with the exact gradient and Hessian).

    The 95 % interval is a percentile bootstrap: the threshold is re-estimated on each resample, and the
    2.5 % and 97.5 % percentiles are reported. How the data are resampled follows the design:

    * *paired* (the benchmark's): every ratio runs the same starts (episode ``e`` has the same seed at every
      ratio), so the outcomes of one start at different ratios are correlated. The *starts* are resampled
      with replacement, and the same resampled set is used at every ratio (a cluster bootstrap); resampling
      within each ratio would treat them as independent and give an interval that is too narrow;
    * *independent* (different episodes at each ratio, known only as counts): the episodes are resampled
      within each ratio (a binomial draw of each ratio's capture count).

    Resamples whose cells are all above 50 % count as a threshold below the sweep (``-inf`` in log ratio),
    all below 50 % as above it (the reverse when the fitted slope is negative); an interval bound outside the
    sweep is reported as ``0`` (lower) or ``inf`` (upper). When the transition is sharper than the grid (one
    of the two ratios bracketing the crossing has a capture rate of exactly 0 % or 100 %, as in a perfectly
    separated sweep), only the logistic shape would place the crossing inside that grid step, so the interval
    is widened to contain the step.

    However the interval was found, it contains its point: ``ci_low <= threshold <= ci_high`` holds by
    construction (:func:`enclose`), also where the point is a grid ratio computed from the config's rounded
    ratios (``exp`` of a mean of their logs) and the interval's end the config's ratio itself.

    The threshold is *not reached* when every ratio's capture rate is above 50 % ("always captures": the
    threshold is below the smallest ratio) or every one is below ("never captures": above the largest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

__all__ = [
    "Z95",
    "SLOPE_PRIOR_SD",
    "wilson_interval",
    "ThresholdFit",
    "fit_logistic",
    "fit_logistic_many",
    "fit_threshold",
    "crossing_status",
    "enclose",
    "CROSSED",
    "ALWAYS",
    "NEVER",
]

FloatArray = NDArray[np.float64]

Z95 = 1.959963984540054
"""The 97.5 % standard normal quantile (two-sided 95 %)."""

SLOPE_PRIOR_SD = 30.0
"""Standard deviation of the weak Gaussian prior on the logistic slope (per unit of log speed ratio)."""

CROSSED = "crossed"
ALWAYS = "always captures"
NEVER = "never captures"


def wilson_interval(k: ArrayLike, n: ArrayLike, z: float = Z95) -> tuple[FloatArray, FloatArray]:
    """Wilson score interval for ``k`` successes out of ``n`` (arrays broadcast); NaN where ``n == 0``."""
    k = np.asarray(k, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    if np.any(k < 0) or np.any(k > n):
        raise ValueError("wilson_interval needs 0 <= k <= n")
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        z2 = z * z
        den = 1.0 + z2 / n
        center = (p + z2 / (2 * n)) / den
        half = z / den * np.sqrt(np.maximum(p * (1 - p) / n + z2 / (4 * n * n), 0.0))
        lo = np.where(n > 0, np.clip(center - half, 0.0, 1.0), np.nan)
        hi = np.where(n > 0, np.clip(center + half, 0.0, 1.0), np.nan)
    # exact ends: the interval of 0/n starts at 0 and of n/n ends at 1 (no rounding residue)
    lo = np.where(k == 0, np.where(n > 0, 0.0, np.nan), lo)
    hi = np.where((k == n) & (n > 0), 1.0, hi)
    return lo, hi


def enclose(point: float, lo: float, hi: float) -> tuple[float, float]:
    """The interval ``(lo, hi)`` widened just enough to contain ``point``: ``lo <= point <= hi`` afterwards.

    A NaN end (no interval) stays NaN; a NaN point leaves the interval as it is. Every interval navgame
    reports with a point estimate goes through this, so rounding (a ratio from the config against one
    computed from it) can never put the point outside its own interval."""
    if math.isnan(point):
        return lo, hi
    if not math.isnan(lo):
        lo = min(lo, point)
    if not math.isnan(hi):
        hi = max(hi, point)
    return lo, hi


# ------------------------------------------------------------------------------------------ logistic fit


def _nll(theta: FloatArray, x: FloatArray, k: FloatArray, n: FloatArray) -> float:
    a, b = theta
    eta = a + b * x
    return float(np.sum(n * np.logaddexp(0.0, eta) - k * eta) + 0.5 * (b / SLOPE_PRIOR_SD) ** 2)


def _grad(theta: FloatArray, x: FloatArray, k: FloatArray, n: FloatArray) -> FloatArray:
    a, b = theta
    r = n * _sigmoid(a + b * x) - k
    return np.array([np.sum(r), np.sum(r * x) + b / SLOPE_PRIOR_SD**2])


def _hess(theta: FloatArray, x: FloatArray, k: FloatArray, n: FloatArray) -> FloatArray:
    a, b = theta
    s = _sigmoid(a + b * x)
    w = n * s * (1 - s)
    return np.array([[np.sum(w), np.sum(w * x)], [np.sum(w * x), np.sum(w * x * x) + 1 / SLOPE_PRIOR_SD**2]])


def _sigmoid(z: ArrayLike) -> FloatArray:
    z = np.asarray(z, dtype=np.float64)
    return np.exp(-np.logaddexp(0.0, -z))


def fit_logistic(log_ratio: ArrayLike, captures: ArrayLike, episodes: ArrayLike) -> tuple[float, float]:
    """Penalized maximum-likelihood ``(a, b)`` of ``P = sigmoid(a + b x)`` from per-ratio counts.

    ``log_ratio`` (R,) are the *centred* log ratios ``x``, ``captures`` and ``episodes`` (R,) the counts.
    Uses :func:`scipy.optimize.minimize` (Newton-CG, exact gradient and Hessian).
    """

    x = np.asarray(log_ratio, np.float64)
    k = np.asarray(captures, np.float64)
    n = np.asarray(episodes, np.float64)
    p = (k.sum() + 0.5) / (n.sum() + 1.0)
    theta0 = np.array([math.log(p / (1 - p)), 0.0])
    opts = {"xtol": 1e-12, "maxiter": 500}
    res = minimize(_nll, theta0, args=(x, k, n), jac=_grad, hess=_hess, method="Newton-CG", options=opts)
    a, b = (float(v) for v in res.x)
    return a, b


def fit_logistic_many(
    x: FloatArray, k: FloatArray, n: FloatArray, iters: int = 100
) -> tuple[FloatArray, FloatArray]:
    """:func:`fit_logistic` of many count vectors at once (the bootstrap's resamples), by a vectorized damped
    Newton method: ``x`` (R,) centred log ratios, ``k`` (S, R) captures, ``n`` (R,) episodes -> ``a, b`` (S,)."""
    S = k.shape[0]
    theta = np.zeros((S, 2))
    p = (k.sum(axis=1) + 0.5) / (n.sum() + 1.0)
    theta[:, 0] = np.log(p / (1 - p))
    ivar = 1.0 / SLOPE_PRIOR_SD**2

    def loss(th: FloatArray) -> FloatArray:
        eta = th[:, :1] + th[:, 1:] * x[None, :]
        return np.sum(n * np.logaddexp(0.0, eta) - k * eta, axis=1) + 0.5 * th[:, 1] ** 2 * ivar

    cur = loss(theta)
    for _ in range(iters):
        eta = theta[:, :1] + theta[:, 1:] * x[None, :]
        s = _sigmoid(eta)
        r = n * s - k
        w = n * s * (1 - s)
        g0, g1 = r.sum(axis=1), (r * x).sum(axis=1) + theta[:, 1] * ivar
        h00, h01, h11 = w.sum(axis=1), (w * x).sum(axis=1), (w * x * x).sum(axis=1) + ivar
        det = h00 * h11 - h01 * h01
        det = np.where(det > 1e-300, det, 1e-300)
        step = np.stack([(h11 * g0 - h01 * g1) / det, (h00 * g1 - h01 * g0) / det], axis=1)
        t = np.ones(S)
        new = theta - step
        nl = loss(new)
        for _ in range(30):  # backtracking where the loss did not decrease
            bad = ~(nl <= cur)
            if not bad.any():
                break
            t = np.where(bad, t * 0.5, t)
            new = np.where(bad[:, None], theta - t[:, None] * step, new)
            nl = np.where(bad, loss(new), nl)
        ok = nl <= cur
        theta = np.where(ok[:, None], new, theta)
        cur = np.where(ok, nl, cur)
        if np.max(np.abs(step * t[:, None])) < 1e-10:
            break
    return theta[:, 0], theta[:, 1]


def _resampled_captures(
    k: FloatArray, n: FloatArray, paired: FloatArray | None, n_boot: int, seed: int
) -> FloatArray:
    """(n_boot, R) bootstrap capture counts: starts resampled across ratios (``paired`` (R, S)), else
    episodes within each ratio."""
    rng = np.random.default_rng(seed)
    if paired is None:
        kb = rng.binomial(n.astype(np.int64)[None, :], (k / n)[None, :], size=(n_boot, k.size))
        return kb.astype(np.float64)
    S = paired.shape[1]
    times = rng.multinomial(S, np.full(S, 1.0 / S), size=n_boot)  # how often each start is drawn
    return (times @ paired.T).astype(np.float64)


def crossing_status(rates: ArrayLike) -> str:
    """``"always captures"`` if every rate is > 0.5, ``"never captures"`` if every one is < 0.5, else
    ``"crossed"``."""
    r = np.asarray(rates, np.float64)
    if r.size == 0:
        raise ValueError("crossing_status needs at least one rate")
    if np.all(r > 0.5):
        return ALWAYS
    if np.all(r < 0.5):
        return NEVER
    return CROSSED


@dataclass(frozen=True)
class ThresholdFit:
    """Result of :func:`fit_threshold`.

    ``status`` is ``"crossed"``, ``"always captures"`` (threshold below ``ratio_min``) or ``"never captures"``
    (above ``ratio_max``); ``threshold``, ``slope`` are NaN unless crossed. ``ci_low``/``ci_high`` are the
    bootstrap percentile bounds (``0``/``inf`` where they lie outside the sweep). ``note`` explains special
    cases in words.
    """

    status: str
    threshold: float
    ci_low: float
    ci_high: float
    slope: float
    ratio_min: float
    ratio_max: float
    episodes: int
    note: str


def fit_threshold(
    ratios: ArrayLike,
    captures: ArrayLike,
    episodes: ArrayLike | None = None,
    *,
    n_boot: int = 300,
    seed: int = 0,
    level: float = 0.95,
) -> ThresholdFit:
    """Capture-failure threshold (see the module docstring) from a paired outcome matrix or from counts.

    ``ratios`` (R,) distinct positive speed ratios, and either

    * ``captures`` an (R, S) 0/1 matrix, ``captures[i, s]`` whether start ``s`` was captured at ratio ``i``
      (the same S starts at every ratio), with ``episodes`` left ``None``: the bootstrap resamples starts;
    * or ``captures`` (R,) and ``episodes`` (R,) counts of independent episodes: it resamples within ratios.

    ``n_boot`` bootstrap resamples (0: no interval), drawn from ``numpy.random.default_rng(seed)``.
    """
    r = np.asarray(ratios, np.float64)
    paired: FloatArray | None = None
    if episodes is None:
        paired = np.asarray(captures, np.float64)
        if paired.ndim != 2 or paired.shape[0] != r.size or paired.shape[1] == 0:
            raise ValueError("without episodes, captures must be an (R ratios, S starts) 0/1 outcome matrix")
        if not np.all((paired == 0) | (paired == 1)):
            raise ValueError("a paired outcome matrix holds 0 (not captured) or 1 (captured)")
        k, n = paired.sum(axis=1), np.full(r.shape, float(paired.shape[1]))
    else:
        k = np.asarray(captures, np.float64)
        n = np.asarray(episodes, np.float64)
    if r.ndim != 1 or r.shape != k.shape or r.shape != n.shape or r.size == 0:
        raise ValueError("ratios, captures and episodes must be 1-D arrays of the same non-zero length")
    if np.any(r <= 0) or not np.all(np.isfinite(r)):
        raise ValueError("speed ratios must be positive and finite")
    if np.any(n <= 0) or np.any(k < 0) or np.any(k > n):
        raise ValueError("need 0 <= captures <= episodes and episodes > 0 at every ratio")
    order = np.argsort(r)
    r, k, n = r[order], k[order], n[order]
    if paired is not None:
        paired = paired[order]
    rmin, rmax, total = float(r[0]), float(r[-1]), int(n.sum())
    status = crossing_status(k / n)
    nan = math.nan
    if status != CROSSED:
        where = f"above 50% at every ratio: threshold < {rmin:g}"
        if status == NEVER:
            where = f"below 50% at every ratio: threshold > {rmax:g}"
        return ThresholdFit(status, nan, nan, nan, nan, rmin, rmax, total, f"capture rate {where}")
    x = np.log(r)
    c = float(x.mean())
    xc = x - c
    a, b = fit_logistic(xc, k, n)
    with np.errstate(over="ignore"):  # a nearly flat fit crosses far outside: 0 or inf, never an error
        thr = float(np.exp(c - a / b)) if b != 0 else (math.inf if a < 0 else 0.0)
    notes = []
    if b < 0:
        notes.append("capture probability decreases with the speed ratio")
    if not (rmin <= thr <= rmax):
        notes.append(
            "fitted crossing lies outside the sweep (the rates cross 50% only marginally or non-monotonically)"
        )
    lo = hi = nan
    if n_boot > 0:
        kb = _resampled_captures(k, n, paired, n_boot, seed)
        pb = kb / n
        logt = np.full(n_boot, nan)
        above = np.all(pb > 0.5, axis=1)
        below = np.all(pb < 0.5, axis=1)
        # a resample that never crosses puts the threshold beyond the sweep, on the side the fit implies
        logt[above] = -math.inf if b >= 0 else math.inf
        logt[below] = math.inf if b >= 0 else -math.inf
        fit = ~(above | below)
        if fit.any():
            ab, bb = fit_logistic_many(xc, kb[fit], n)
            with np.errstate(divide="ignore", invalid="ignore"):
                lt = c - ab / bb
            lt = np.where(bb == 0, np.where(ab < 0, math.inf, -math.inf), lt)
            logt[fit] = lt
        alpha = (1 - level) / 2
        qlo = float(np.quantile(logt, alpha, method="inverted_cdf"))
        qhi = float(np.quantile(logt, 1 - alpha, method="inverted_cdf"))
        with np.errstate(over="ignore"):  # exp(-inf) = 0, exp(inf) = inf; a huge finite bound is inf too
            lo, hi = float(np.exp(qlo)), float(np.exp(qhi))
        if lo == 0.0 or hi == math.inf:
            notes.append("CI extends beyond the sweep")
    # a transition sharper than the grid: the crossing's bracketing ratios include a 0 % or 100 % cell, so
    # the logistic shape (not the data) would decide where inside the grid step the curve crosses 50 %
    side = np.sign(k / n - 0.5)
    pairs = [i for i in range(r.size - 1) if side[i] != side[i + 1] or side[i] == 0]
    if pairs:
        lthr = math.log(thr) if thr > 0 else -math.inf

        def dist(j: int) -> float:
            return 0.0 if x[j] <= lthr <= x[j + 1] else min(abs(lthr - x[j]), abs(lthr - x[j + 1]))

        i = min(pairs, key=dist)
        if {k[i] / n[i], k[i + 1] / n[i + 1]} & {0.0, 1.0}:
            lo = min(lo, float(r[i])) if lo == lo else float(r[i])
            hi = max(hi, float(r[i + 1])) if hi == hi else float(r[i + 1])
            notes.append(
                f"transition sharper than the grid step {r[i]:g}-{r[i + 1]:g}: CI includes that step"
            )
    lo, hi = enclose(thr, lo, hi)
    return ThresholdFit(CROSSED, thr, lo, hi, b, rmin, rmax, total, "; ".join(notes))
