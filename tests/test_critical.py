"""navgame.bench.critical: batched bisection of per-start critical ratios, capture curve, median threshold.

Every check is against an independent computation: the known critical ratios of a synthetic ``run``, a
brute-force evaluation of the same ``run`` on a grid, the generating distribution (coverage), or closed
forms (binomial order-statistic ranks).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.stats import binom, norm

from navgame.bench.critical import (
    ALWAYS,
    CROSSED,
    NEVER,
    Status,
    bisect_critical_ratios,
    grid_counts,
    log_grid,
)
from navgame.bench.critical_stats import (
    ThresholdEstimate,
    capture_curve,
    intervals_agree,
    median_threshold,
    order_statistic_ranks,
)

MU, SIGMA = math.log(2.0), 0.35  # lognormal critical ratios: median 2


class Monotone:
    """Synthetic monotone starts: seed ``s`` captures iff ``r > rstar[s]``. Records every call."""

    def __init__(self, rstar: np.ndarray) -> None:
        self.rstar = np.asarray(rstar, np.float64)
        self.batches: list[int] = []

    def __call__(self, seeds: np.ndarray, ratios: np.ndarray) -> np.ndarray:
        assert seeds.dtype == np.int64 and ratios.dtype == np.float64 and seeds.shape == ratios.shape
        self.batches.append(seeds.size)
        return ratios > self.rstar[seeds]


class Window(Monotone):
    """Seeds in ``window`` capture only for ``a < r <= b`` (non-monotone); the others as :class:`Monotone`."""

    def __init__(self, rstar: np.ndarray, window: dict[int, tuple[float, float]]) -> None:
        super().__init__(rstar)
        self.window = window

    def __call__(self, seeds: np.ndarray, ratios: np.ndarray) -> np.ndarray:
        out = super().__call__(seeds, ratios)
        for s, (a, b) in self.window.items():
            m = seeds == s
            out[m] = (ratios[m] > a) & (ratios[m] <= b)
        return out


def brute(run: Monotone, n: int, ratios: np.ndarray) -> np.ndarray:
    """Fraction of the n starts captured at each ratio, by running every (start, ratio) pair."""
    s = np.repeat(np.arange(n), ratios.size)
    r = np.tile(ratios, n)
    return run(s, r).reshape(n, ratios.size).mean(axis=0)


def lognormal(n: int, seed: int) -> np.ndarray:
    return np.exp(np.random.default_rng(seed).normal(MU, SIGMA, n))


# ------------------------------------------------------------------------------------------ bisection


@pytest.mark.parametrize("rtol", [0.05, 0.01, 0.002])
def test_bisection_recovers_each_critical_ratio(rtol: float) -> None:
    rstar = lognormal(300, 1)
    lo, hi = 0.2, 20.0  # wide enough that nothing is censored
    cr = bisect_critical_ratios(Monotone(rstar), np.arange(300), lo, hi, rtol=rtol)
    assert np.all(cr.status == Status.RESOLVED)
    assert np.all((cr.lower <= rstar) & (rstar < cr.upper))
    assert np.all(cr.upper / cr.lower <= (1 + rtol) * (1 + 1e-12))
    # the geometric mean is within half the (log) tolerance of the true value
    assert np.all(np.abs(np.log(cr.estimate / rstar)) <= 0.5 * math.log1p(rtol) + 1e-12)
    np.testing.assert_allclose(cr.estimate, np.sqrt(cr.lower * cr.upper))


@pytest.mark.parametrize(("lo", "hi", "rtol", "probes"), [(1.0, 4.0, 0.01, 8), (0.5, 8.0, 0.02, 5),
                                                          (1.0, 1.5, 0.001, 2)])  # fmt: skip
def test_run_calls_and_episode_count(lo: float, hi: float, rtol: float, probes: int) -> None:
    n = 250
    rstar = lognormal(n, 2)
    run = Monotone(rstar)
    cr = bisect_critical_ratios(run, np.arange(n), lo, hi, rtol=rtol, probes=probes)
    rounds = math.ceil(math.log2(math.log(hi / lo) / math.log1p(rtol)))
    assert cr.calls == len(run.batches) == 1 + rounds
    assert cr.episodes == sum(run.batches)
    n_bis = cr.count(Status.RESOLVED)
    # one grid batch over every start, then one batch per round over all unresolved starts
    assert run.batches == [n * probes] + [n_bis] * rounds
    assert cr.episodes == n * probes + n_bis * rounds
    assert cr.count(Status.ALWAYS) == np.sum(rstar < lo) and cr.count(Status.NEVER) == np.sum(rstar >= hi)


def test_grid_bracket_saves_rounds_and_gives_the_same_answer() -> None:
    n, lo, hi, rtol, probes = 300, 1.0, 4.0, 0.01, 9
    rstar = lognormal(n, 3)
    a = bisect_critical_ratios(Monotone(rstar), np.arange(n), lo, hi, rtol=rtol, probes=probes)
    run = Monotone(rstar)
    b = bisect_critical_ratios(run, np.arange(n), lo, hi, rtol=rtol, probes=probes, grid_bracket=True)
    rounds = math.ceil(math.log2(math.log(hi / lo) / (probes - 1) / math.log1p(rtol)))
    assert b.calls == 1 + rounds == a.calls - 3  # log2(probes - 1) = 3 rounds fewer
    assert b.episodes < a.episodes
    np.testing.assert_array_equal(a.status, b.status)
    ok = b.status == Status.RESOLVED
    assert np.all((b.lower[ok] <= rstar[ok]) & (rstar[ok] < b.upper[ok]))
    assert np.all(b.upper[ok] / b.lower[ok] <= (1 + rtol) * (1 + 1e-12))


def test_log_grid_and_input_validation() -> None:
    g = log_grid(1.0, 4.0, 5)
    assert g[0] == 1.0 and g[-1] == 4.0
    np.testing.assert_allclose(g, [1.0, math.sqrt(2), 2.0, 2 * math.sqrt(2), 4.0], rtol=1e-11)
    assert list(log_grid(0.25, 8.0, 11)[::2]) == [0.25, 0.5, 1.0, 2.0, 4.0, 8.0]  # round ratios exact
    run = Monotone(np.ones(3))
    with pytest.raises(ValueError):
        bisect_critical_ratios(run, np.arange(3), 2.0, 1.0)
    with pytest.raises(ValueError):
        bisect_critical_ratios(run, np.arange(3), 1.0, 2.0, probes=1)
    with pytest.raises(ValueError):
        bisect_critical_ratios(run, np.arange(3), 1.0, 2.0, rtol=0.0)
    with pytest.raises(ValueError):
        bisect_critical_ratios(run, np.array([0.5, 1.0]), 1.0, 2.0)
    with pytest.raises(ValueError):
        bisect_critical_ratios(lambda s, r: np.ones(1, bool), np.arange(3), 1.0, 2.0)


# ------------------------------------------------------------------------------------------ censoring


def test_censored_starts_and_their_curve_values() -> None:
    lo, hi = 1.0, 4.0
    # 2 always, 2 resolved, 3 never (r* = 4.0 fails at hi: capture needs r > r*)
    rstar = np.array([0.3, 0.9, 2.0, 2.5, 5.0, 4.0, 100.0])
    cr = bisect_critical_ratios(Monotone(rstar), np.arange(7), lo, hi, rtol=0.01)
    S = Status
    assert list(cr.status) == [S.ALWAYS, S.ALWAYS, S.RESOLVED, S.RESOLVED, S.NEVER, S.NEVER, S.NEVER]
    assert cr.counts() == {"RESOLVED": 2, "ALWAYS": 2, "NEVER": 3, "NONMONOTONE": 0}
    assert np.all(cr.lower[:2] == 0) and np.all(cr.upper[:2] == lo)
    assert np.all(cr.lower[4:] == hi) and np.all(np.isinf(cr.upper[4:]))
    assert np.all(np.isnan(cr.estimate[[0, 1, 4, 5, 6]]))
    r = np.array([lo, 1.5, 2.2, 3.0, hi])
    p, low, high = capture_curve(cr, r)
    # always starts captured at every r >= lo, never starts never captured at r <= hi
    np.testing.assert_array_equal(p * 7, [2, 2, 3, 4, 4])
    np.testing.assert_array_equal(p, brute(Monotone(rstar), 7, r))
    assert np.all((low <= p) & (p <= high))
    # outside the probed range: NaN
    p, low, high = capture_curve(cr, [0.5, 0.999, 4.01, 10.0])
    assert np.all(np.isnan(p)) and np.all(np.isnan(low)) and np.all(np.isnan(high))


def test_all_always_and_all_never_medians() -> None:
    cr = bisect_critical_ratios(Monotone(np.full(20, 0.5)), np.arange(20), 1.0, 4.0)
    assert cr.calls == 1 and cr.count(Status.ALWAYS) == 20
    est = median_threshold(cr)
    assert est.status == ALWAYS and math.isnan(est.threshold)
    assert est.ci_low == 0.0 and est.ci_high == 1.0 and est.n_always == 20
    assert "threshold < 1" in est.note
    np.testing.assert_array_equal(capture_curve(cr, [1.0, 2.0, 4.0])[0], [1.0, 1.0, 1.0])

    cr = bisect_critical_ratios(Monotone(np.full(20, 9.0)), np.arange(20), 1.0, 4.0)
    est = median_threshold(cr)
    assert est.status == NEVER and math.isnan(est.threshold)
    assert est.ci_low == 4.0 and math.isinf(est.ci_high) and est.n_never == 20
    np.testing.assert_array_equal(capture_curve(cr, [1.0, 2.0, 4.0])[0], [0.0, 0.0, 0.0])


def test_median_censored_when_more_than_half_always() -> None:
    rstar = np.concatenate([np.full(11, 0.5), np.linspace(1.5, 3.0, 9)])  # 11 of 20 capture at lo
    est = median_threshold(bisect_critical_ratios(Monotone(rstar), np.arange(20), 1.0, 4.0))
    assert est.status == ALWAYS and est.ci_low == 0.0 and est.ci_high > 1.0  # upper bound still informative
    rstar = np.concatenate([np.full(10, 0.5), np.linspace(1.5, 3.0, 10)])  # exactly half: median rank 10
    est = median_threshold(bisect_critical_ratios(Monotone(rstar), np.arange(20), 1.0, 4.0))
    assert est.status == ALWAYS  # ceil(20 / 2) = 10th smallest is censored
    rstar = np.concatenate([np.full(9, 0.5), np.linspace(1.5, 3.0, 11)])
    est = median_threshold(bisect_critical_ratios(Monotone(rstar), np.arange(20), 1.0, 4.0))
    assert est.status == CROSSED and est.bracket_low <= 1.5 < est.bracket_high


# ------------------------------------------------------------------------------------------ non-monotone


def test_nonmonotone_window_starts_flagged_and_curve_exact_on_grid() -> None:
    n, lo, hi, probes = 60, 1.0, 4.0, 8
    rstar = lognormal(n, 4)
    grid = log_grid(lo, hi, probes)
    # windows that contain at least one grid ratio, so the grid sees the capture and the later failure
    window = {3: (1.1, 1.5), 17: (1.9, 2.4), 42: (0.5, 1.3), 59: (2.5, 3.5)}
    run = Window(rstar, window)
    cr = bisect_critical_ratios(run, np.arange(n), lo, hi, probes=probes)
    flagged = set(np.flatnonzero(cr.status == Status.NONMONOTONE).tolist())
    assert flagged == set(window) and cr.n_nonmonotone == 4
    # capture curve at the grid ratios = brute-force grid fraction of the same run, exactly
    p, low, high = capture_curve(cr, grid)
    np.testing.assert_array_equal(p, brute(Window(rstar, window), n, grid))
    assert np.all((low <= p) & (p <= high))
    # bracket rule: lower = the largest ratio where it failed (here hi: every window closes below hi)
    for s in window:
        assert cr.lower[s] == hi and np.isinf(cr.upper[s])
    est = median_threshold(cr)
    assert est.n_nonmonotone == 4 and "non-monotone" in est.note


def test_nonmonotone_dip_uses_ratio_above_which_always_captured() -> None:
    # seed 0 captures for r > 1.2 except a dip (2.0, 2.6] of failures: bisection (midpoint 2.0) never sees it
    lo, hi, probes = 1.0, 4.0, 8
    grid = log_grid(lo, hi, probes)

    def run(seeds: np.ndarray, ratios: np.ndarray) -> np.ndarray:
        return (ratios > 1.2) & ~((ratios > 2.0) & (ratios <= 2.6))

    cr = bisect_critical_ratios(run, np.zeros(1, np.int64), lo, hi, probes=probes)
    assert cr.status[0] == Status.NONMONOTONE
    fail = grid[~run(np.zeros(probes, np.int64), grid)]
    assert cr.lower[0] == fail.max()  # the largest grid failure (in the dip), above the bisected 1.2
    assert cr.upper[0] == grid[grid > fail.max()].min()
    p, _, _ = capture_curve(cr, grid)
    np.testing.assert_array_equal(p, run(np.zeros(probes, np.int64), grid).astype(float))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    t=st.lists(
        st.tuples(st.floats(0.5, 5.0), st.floats(0.5, 5.0), st.floats(0.5, 5.0)), min_size=1, max_size=30
    ),
    probes=st.integers(2, 10),
    rtol=st.sampled_from([0.1, 0.01]),
    gb=st.booleans(),
)
def test_property_arbitrary_outcomes(t: list[tuple[float, float, float]], probes: int, rtol: float,
                                     gb: bool) -> None:  # fmt: skip
    """Seed s captures iff r in (a, b] or r > c (a mix of monotone and window starts)."""
    abc = np.array(t)
    a, b, c = abc[:, 0], abc[:, 1], abc[:, 2]

    def run(seeds: np.ndarray, ratios: np.ndarray) -> np.ndarray:
        return ((ratios > a[seeds]) & (ratios <= b[seeds])) | (ratios > c[seeds])

    n, lo, hi = len(t), 1.0, 4.0
    cr = bisect_critical_ratios(run, np.arange(n), lo, hi, rtol=rtol, probes=probes, grid_bracket=gb)
    grid = cr.grid
    gout = run(np.repeat(np.arange(n), probes), np.tile(grid, n)).reshape(n, probes)
    np.testing.assert_array_equal(cr.grid_captured, gout)
    np.testing.assert_array_equal(capture_curve(cr, grid)[0], gout.mean(axis=0))
    # a grid that is not a step function is always flagged
    not_step = np.any(gout[:, :-1] & ~gout[:, 1:], axis=1)
    assert np.all(cr.status[not_step] == Status.NONMONOTONE)
    # seeds that are monotone on [lo, hi] (window empty or swallowed) are never flagged, and are exact
    # monotone over all r iff the window is empty (b <= a) or reaches the upper ray (c <= b)
    mono = (b <= a) | (c <= b)
    mono_r = np.where(b <= a, c, np.minimum(a, c))[mono]
    assert not np.any(cr.status[mono] == Status.NONMONOTONE)
    lw, up = cr.lower[mono], cr.upper[mono]
    inside = (mono_r >= lo) & (mono_r < hi)
    assert np.all((lw[inside] <= mono_r[inside]) & (mono_r[inside] < up[inside]))
    assert np.all(cr.status[mono][mono_r < lo] == Status.ALWAYS)
    assert np.all(cr.status[mono][mono_r >= hi] == Status.NEVER)
    # bracket ends are evaluated outcomes: a failure at lower, a capture at upper
    fin = (cr.lower > 0) & np.isfinite(cr.upper)
    idx = np.flatnonzero(fin)
    assert not np.any(run(idx, cr.lower[fin])) and np.all(run(idx, cr.upper[fin]))
    est = median_threshold(cr)
    assert est.n_nonmonotone == cr.n_nonmonotone


# ------------------------------------------------------------------------------------------ curve vs brute force


def test_curve_matches_fine_grid_brute_force() -> None:
    n, lo, hi, rtol = 400, 1.0, 4.0, 0.01
    rstar = lognormal(n, 5)
    cr = bisect_critical_ratios(Monotone(rstar), np.arange(n), lo, hi, rtol=rtol)
    fine = np.exp(np.linspace(math.log(lo), math.log(hi), 301))
    p, low, high = capture_curve(cr, fine)
    run = Monotone(rstar)
    exact = brute(run, n, fine)
    # within the tolerance: a start can be misclassified at r only if its bracket contains r
    amb = ((cr.lower[:, None] < fine) & (fine < cr.upper[:, None])).sum(axis=0) / n
    assert np.all(np.abs(p - exact) <= amb + 1e-12)
    assert np.max(np.abs(p - exact)) <= 0.02 and np.mean(np.abs(p - exact)) <= 0.005
    # ... and in the ratio direction: bounded by the brute curve at r / (1 + rtol) and r (1 + rtol)
    assert np.all(brute(run, n, fine / (1 + rtol)) <= p) and np.all(p <= brute(run, n, fine * (1 + rtol)))
    # the band's bracket part contains the exact fraction
    eps = math.sqrt(math.log(2 / 0.05) / (2 * n))
    assert np.all((low <= exact) & (exact <= high))
    assert np.all(high - low <= 2 * eps + amb + 1e-12)
    # exact at the probe grid
    np.testing.assert_array_equal(capture_curve(cr, cr.grid)[0], brute(run, n, cr.grid))


def test_dkw_band_covers_true_cdf() -> None:
    reps, n, alpha = 400, 100, 0.05
    lo, hi = 1.0, 4.0
    ratios = np.exp(np.linspace(math.log(lo), math.log(hi), 40))
    true = norm.cdf((np.log(ratios) - MU) / SIGMA)  # P(capture | r) = P(r* < r)
    rng = np.random.default_rng(6)
    hits = 0
    for _ in range(reps):
        rstar = np.exp(rng.normal(MU, SIGMA, n))
        cr = bisect_critical_ratios(Monotone(rstar), np.arange(n), lo, hi, rtol=0.02)
        _, low, high = capture_curve(cr, ratios, alpha=alpha)
        hits += bool(np.all((low <= true) & (true <= high)))
    assert hits / reps >= 0.95


# ------------------------------------------------------------------------------------------ median


def test_order_statistic_ranks_closed_forms() -> None:
    # n = 10: the classic [X_(2), X_(9)] with coverage 1 - 2 * 11/1024
    j, k, cov = order_statistic_ranks(10, 0.05)
    assert (j, k) == (2, 9) and cov == pytest.approx(1 - 22 / 1024)
    for n in (5, 6, 20, 101, 200):
        j, k, cov = order_statistic_ranks(n, 0.05)
        assert k == n + 1 - j
        if j == 0:
            assert n <= 5 and cov == 1.0  # 2 / 2^5 > 0.05
        else:
            assert binom.cdf(j - 1, n, 0.5) <= 0.025 < binom.cdf(j, n, 0.5)
            assert cov >= 0.95
    est = median_threshold(bisect_critical_ratios(Monotone(np.full(5, 2.0)), np.arange(5), 1.0, 4.0))
    assert est.ci_low == 0.0 and math.isinf(est.ci_high) and "too few" in est.note


def test_median_point_and_bracket() -> None:
    for n in (99, 100):
        rstar = lognormal(n, 7)
        cr = bisect_critical_ratios(Monotone(rstar), np.arange(n), 1.0, 4.0, rtol=0.005)
        est = median_threshold(cr)
        sample = float(np.quantile(rstar, 0.5, method="inverted_cdf"))
        assert est.status == CROSSED
        assert est.bracket_low <= sample < est.bracket_high
        assert est.bracket_high / est.bracket_low <= 1.005 * (1 + 1e-12)
        assert abs(math.log(est.threshold / sample)) <= 0.5 * math.log1p(0.005) + 1e-12
        # the interval contains the exact order-statistic interval of the true r*
        j, k, _ = order_statistic_ranks(n)
        srt = np.sort(rstar)
        assert est.ci_low <= srt[j - 1] and srt[k - 1] <= est.ci_high
        assert est.episodes == cr.episodes


def test_median_ci_coverage() -> None:
    reps, n = 200, 200
    rng = np.random.default_rng(8)
    true_median = math.exp(MU)
    hits = 0
    for _ in range(reps):
        rstar = np.exp(rng.normal(MU, SIGMA, n))
        est = median_threshold(bisect_critical_ratios(Monotone(rstar), np.arange(n), 1.0, 4.0, rtol=0.01))
        hits += est.ci_low <= true_median <= est.ci_high
    assert hits / reps >= 0.93


# ------------------------------------------------------------------------------------------ comparison


def test_intervals_agree() -> None:
    assert intervals_agree((1.0, 2.0), (2.0, 3.0)) and intervals_agree((1.0, 3.0), (1.5, 2.0))
    assert not intervals_agree((1.0, 1.9), (2.0, 3.0))
    with pytest.raises(ValueError):
        intervals_agree((1.0, math.nan), (1.0, 2.0))
    rstar = lognormal(50, 9)
    est = median_threshold(bisect_critical_ratios(Monotone(rstar), np.arange(50), 1.0, 4.0))
    assert isinstance(est, ThresholdEstimate)
    assert intervals_agree(est, (est.ci_low, est.ci_high))
    assert not intervals_agree(est, (est.ci_high * 1.01, 10.0))

    class NotReached:  # duck-typed like navgame.stats.ThresholdFit for a not-reached threshold
        status, ci_low, ci_high, ratio_min, ratio_max = ALWAYS, math.nan, math.nan, 1.0, 4.0

    assert intervals_agree(NotReached(), (0.5, 0.9)) and not intervals_agree(NotReached(), (1.1, 2.0))


def test_agrees_with_grid_logistic_fit_on_same_starts() -> None:
    from navgame.bench import stats

    n = 400
    rstar = lognormal(n, 10)
    cr = bisect_critical_ratios(Monotone(rstar), np.arange(n), 1.0, 4.0, probes=8)
    r, k, e = grid_counts(cr)
    np.testing.assert_array_equal(k, cr.grid_captured.sum(axis=0))
    fit = stats.fit_threshold(r, k, e, n_boot=200, seed=0)
    est = median_threshold(cr)
    assert fit.status == CROSSED and est.status == CROSSED
    assert intervals_agree(est, fit)
