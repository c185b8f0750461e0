"""navgame.bench.stats: Wilson interval closed forms, logistic threshold recovery, not-reached cases, and the
coverage of the threshold's interval on a paired design (the same starts at every ratio)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navgame.bench.stats import (
    ALWAYS,
    CROSSED,
    NEVER,
    Z95,
    crossing_status,
    fit_logistic,
    fit_logistic_many,
    fit_threshold,
    wilson_interval,
)


def test_wilson_known_values() -> None:
    lo, hi = wilson_interval([0, 5, 10], [10, 10, 10])
    z2 = Z95**2
    # closed forms: 0/n -> [0, z^2/(n+z^2)], n/n -> [n/(n+z^2), 1]; 5/10 symmetric about 1/2
    assert lo[0] == 0.0 and hi[0] == pytest.approx(z2 / (10 + z2), abs=1e-12)
    assert hi[2] == 1.0 and lo[2] == pytest.approx(10 / (10 + z2), abs=1e-12)
    half = Z95 / (1 + z2 / 10) * math.sqrt(0.25 / 10 + z2 / 400)
    assert lo[1] == pytest.approx(0.5 - half, abs=1e-12) and hi[1] == pytest.approx(0.5 + half, abs=1e-12)
    # published values (e.g. Newcombe 1998 style tables), 4 decimals
    assert (round(float(hi[0]), 4), round(float(lo[1]), 4), round(float(hi[1]), 4)) == (
        0.2775,
        0.2366,
        0.7634,
    )


def test_wilson_edge_cases() -> None:
    lo, hi = wilson_interval(0, 0)
    assert math.isnan(float(lo)) and math.isnan(float(hi))
    lo, hi = wilson_interval([1], [1000])
    assert 0 < lo[0] < 0.001 < hi[0] < 0.01
    with pytest.raises(ValueError):
        wilson_interval([3], [2])


def _synthetic(thr: float, slope: float, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.array([1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
    p = 1 / (1 + np.exp(-slope * (np.log(r) - math.log(thr))))
    k = np.random.default_rng(seed).binomial(n, p)
    return r, k, np.full(r.size, n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_logistic_threshold_recovered_within_ci(seed: int) -> None:
    r, k, n = _synthetic(2.2, 6.0, 300, seed)
    fit = fit_threshold(r, k, n, n_boot=300, seed=seed)
    assert fit.status == CROSSED
    assert fit.ci_low <= 2.2 <= fit.ci_high
    assert abs(fit.threshold - 2.2) < 0.15
    assert fit.slope == pytest.approx(6.0, rel=0.35)
    assert fit.ci_low < fit.threshold < fit.ci_high


def test_scipy_fit_and_vectorized_newton_agree() -> None:
    r, k, n = _synthetic(1.7, 4.0, 200, 5)
    x = np.log(r) - np.log(r).mean()
    a, b = fit_logistic(x, k, n)
    a2, b2 = fit_logistic_many(x, k[None, :].astype(float), n.astype(float))
    assert a2[0] == pytest.approx(a, abs=1e-6) and b2[0] == pytest.approx(b, abs=1e-6)


def test_not_reached_always_and_never() -> None:
    r = [1.0, 2.0, 3.0]
    fit = fit_threshold(r, [30, 35, 40], [40, 40, 40])
    assert fit.status == ALWAYS and math.isnan(fit.threshold) and "< 1" in fit.note
    fit = fit_threshold(r, [0, 3, 10], [40, 40, 40])
    assert fit.status == NEVER and math.isnan(fit.threshold) and "> 3" in fit.note
    assert crossing_status([0.6, 0.4]) == CROSSED


def test_separated_outcomes_give_the_grid_step() -> None:
    fit = fit_threshold([1.0, 2.0, 2.5, 3.0], [0, 0, 50, 50], [50, 50, 50, 50], n_boot=100)
    assert fit.status == CROSSED
    assert 2.0 < fit.threshold < 2.5
    assert (fit.ci_low, fit.ci_high) == (2.0, 2.5)


def test_transition_sharper_than_the_grid_widens_the_ci_to_the_step() -> None:
    # 0 % at 2.0, 80 % at 2.25: the crossing is somewhere in (2.0, 2.25); the logistic alone would pin it
    fit = fit_threshold([1.5, 2.0, 2.25, 2.5], [0, 0, 160, 200], [200] * 4, n_boot=200)
    assert 2.0 < fit.threshold < 2.25
    assert fit.ci_low <= 2.0 and fit.ci_high >= 2.2 and "sharper" in fit.note
    # a smooth curve keeps the bootstrap interval, narrower than the grid step
    r, k, n = _synthetic(2.2, 6.0, 300, 0)
    fit = fit_threshold(r, k, n, n_boot=200)
    assert "sharper" not in fit.note and fit.ci_high - fit.ci_low < 0.5


def test_decreasing_capture_and_open_ci() -> None:
    fit = fit_threshold([1.0, 2.0, 3.0, 4.0], [39, 30, 12, 2], [40, 40, 40, 40], n_boot=200)
    assert fit.status == CROSSED and fit.slope < 0 and "decreases" in fit.note
    # barely crossing at the last ratio: resamples that never cross push the upper bound beyond the sweep
    fit = fit_threshold([1.0, 2.0, 3.0], [40, 30, 19], [40, 40, 40], n_boot=300)
    assert fit.status == CROSSED and fit.ci_high == math.inf


def test_bad_input() -> None:
    with pytest.raises(ValueError):
        fit_threshold([1.0, -2.0], [1, 1], [2, 2])
    with pytest.raises(ValueError):
        fit_threshold([1.0, 2.0], [3, 1], [2, 2])


def _paired_design(
    rng: np.random.Generator, thr: float, slope: float, starts: int, r: np.ndarray
) -> np.ndarray:
    """(R, S) captures of a paired sweep: start s has a critical ratio c_s (log c_s logistic about log thr),
    captured at every ratio above it, so P(capture | r) = sigmoid(slope (log r - log thr)) exactly."""
    log_c = math.log(thr) + rng.logistic(0.0, 1.0 / slope, size=starts)
    return (np.log(r)[:, None] > log_c[None, :]).astype(np.float64)


def _coverage(paired: bool, reps: int = 200, thr: float = 2.2, starts: int = 40) -> float:
    r = np.array([1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
    rng = np.random.default_rng(0)
    hits = 0
    for i in range(reps):
        m = _paired_design(rng, thr, 4.0, starts, r)
        if paired:
            fit = fit_threshold(r, m, n_boot=100, seed=i)
        else:  # the same data as counts: the bootstrap treats the ratios as independent
            fit = fit_threshold(r, m.sum(axis=1), np.full(r.size, starts), n_boot=100, seed=i)
        hits += fit.ci_low <= thr <= fit.ci_high
    return hits / reps


def test_paired_design_interval_covers_at_the_nominal_level() -> None:
    # resampling starts (the same set at every ratio) keeps the 95 % interval honest on a paired sweep ...
    assert _coverage(paired=True) >= 0.90  # 0.945 measured (0.941 over 1000 reps)
    # ... where resampling within each ratio is overconfident (0.73 measured)
    assert _coverage(paired=False) < 0.85


def test_paired_matrix_gives_the_counts_point_estimate() -> None:
    r = np.array([1.0, 1.5, 2.0, 2.5, 3.0, 4.0])
    m = _paired_design(np.random.default_rng(3), 2.2, 4.0, 60, r)
    paired = fit_threshold(r, m, n_boot=50)
    counts = fit_threshold(r, m.sum(axis=1), np.full(r.size, 60), n_boot=50)
    assert paired.threshold == counts.threshold and paired.slope == counts.slope
    assert paired.episodes == counts.episodes == r.size * 60 and paired.status == CROSSED
    # ratios given out of order: the rows of the matrix follow them
    order = np.array([3, 0, 5, 1, 4, 2])
    assert fit_threshold(r[order], m[order], n_boot=50) == paired
    with pytest.raises(ValueError, match="outcome matrix"):
        fit_threshold(r, m[:-1])
    with pytest.raises(ValueError, match="0 \\(not captured\\) or 1"):
        fit_threshold(r, 2 * m)


# ----------------------------------------------------------------------------- across training seeds


def test_seed_variant_groups_specs_that_differ_only_in_the_seed():
    from navgame.bench.seeds import seed_variant

    assert seed_variant("ppo:runs/r/seed-3/model.zip") == ("ppo:runs/r/seed-*/model.zip", 3)
    assert seed_variant("nfsafe:ppo:runs/r/seed-12/model.zip,layer=0.1") == (
        "nfsafe:ppo:runs/r/seed-*/model.zip,layer=0.1",
        12,
    )
    assert seed_variant("navfn:k=10") is None


def test_iqm_is_the_mean_of_the_middle_half_and_its_interval_covers_it():
    from navgame.bench.seeds import bootstrap_iqm, iqm

    assert iqm([5.0, 1.0, 3.0, 100.0, 2.0]) == pytest.approx((2 + 3 + 5) / 3)  # 5 seeds: drop 1 each end
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert iqm([1.0, 2.0, np.inf, np.inf, np.inf]) == np.inf  # beyond the sweep in the middle: beyond
    assert iqm([1.0, 2.0, 3.0, 4.0, np.inf]) == pytest.approx(3.0)  # one outlier seed is trimmed
    lo, hi = bootstrap_iqm([0.1, 0.2, 0.3, 0.4, 0.9])
    assert 0.1 <= lo <= iqm([0.1, 0.2, 0.3, 0.4, 0.9]) <= hi <= 0.9
    assert bootstrap_iqm([0.5] * 5) == (0.5, 0.5)


def test_seed_rows_pool_each_seed_over_ratios_at_least_one():
    from navgame.bench.seeds import seed_rows

    def row(ctrl, ratio, cap, col, n=10):
        return {"controller": ctrl, "adversary": "intercept", "scenario": "swarm4", "speed_ratio": str(ratio),
                "captures": str(cap), "collisions": str(col), "episodes": str(n)}  # fmt: skip

    summary = []
    for sd, (cap1, cap2) in enumerate([(2, 6), (4, 8), (10, 10)]):
        spec = f"ppo:runs/r/seed-{sd}/model.zip"
        summary += [row(spec, 0.5, 0, 10), row(spec, 1.0, cap1, 1), row(spec, 2.0, cap2, 0)]
    robust = [
        {"controller": f"ppo:runs/r/seed-{sd}/model.zip", "scenario": "swarm4", "status": st, "threshold": v,
         "ci_low": lo, "ci_high": hi, "adversary": "intercept", "adversaries": "1", "method": "grid"}
        for sd, (st, v, lo, hi) in enumerate(
            [("crossed", "1.5", "1.2", "1.8"), ("crossed", "2.5", "2", "3"), ("never captures", "nan", "2.0", "inf")]
        )
    ]  # fmt: skip
    rows = {r["metric"]: r for r in seed_rows(summary, [], robust) if r["role"] == "controller"}
    cap = [(2 + 6) / 20, (4 + 8) / 20, 20 / 20]  # ratio 0.5 left out
    assert float(rows["capture_rate"]["iqm"]) == pytest.approx(sum(cap) / 3)  # 3 seeds: nothing to trim
    assert rows["capture_rate"]["per_seed"].split() == [f"{c:.4g}" for c in cap]
    assert float(rows["collision_rate"]["max"]) == pytest.approx(1 / 20)
    assert rows["robust_threshold"]["per_seed"] == "1.5 2.5 inf"
    assert rows["robust_threshold"]["variant"] == "ppo:runs/r/seed-*/model.zip"


# ------------------------------------------------------------------------- intervals contain their point

GRID7 = [1.0, 1.41421356237, 2.0, 2.82842712475, 4.0, 5.65685424949, 8.0]
"""redteam_fig4.toml's ratios as the config writes them (12 digits): exp(mean log) of them is not one of them."""


def test_interval_contains_its_threshold_even_at_a_rounded_grid_ratio() -> None:
    # two starts: captured at 2 and 2.83, half at 4, neither at 5.66, both at 8 (non-monotone). The fit crosses
    # at sqrt(8) computed from the logs, 5e-12 below the config's 2.82842712475, while the sharp-transition rule
    # puts the interval's lower end on that config ratio (the `navgame bench` crash of issue #24)
    cap = np.array([[0, 0], [0, 0], [1, 1], [1, 1], [1, 0], [0, 0], [1, 1]], float)
    fit = fit_threshold(GRID7, cap, n_boot=0)
    assert fit.status == CROSSED and abs(fit.threshold - 2.82842712475) < 1e-9
    assert fit.ci_low <= fit.threshold <= fit.ci_high
    assert fit.ci_high == 4.0  # the step above is still in the interval


def test_interval_contains_its_threshold_on_random_paired_outcomes() -> None:
    rng = np.random.default_rng(0)
    checked = 0
    for t in range(300):
        p = rng.choice([0.0, 0.1, 0.3, 0.5, 0.7, 1.0], size=len(GRID7))
        cap = (rng.random((len(GRID7), int(rng.integers(2, 10)))) < p[:, None]).astype(float)
        fit = fit_threshold(GRID7, cap, n_boot=0 if t % 2 else 40, seed=t)  # never an OverflowError either
        if fit.status == CROSSED and not math.isnan(fit.ci_low):
            checked += 1
            assert fit.ci_low <= fit.threshold <= fit.ci_high, (t, fit)
    assert checked > 100


def test_enclose_widens_only_as_far_as_the_point() -> None:
    from navgame.bench.stats import enclose

    assert enclose(2.5, 2.0, 2.4) == (2.0, 2.5) and enclose(1.5, 2.0, 3.0) == (1.5, 3.0)
    assert enclose(2.5, 2.0, 3.0) == (2.0, 3.0)
    lo, hi = enclose(2.5, math.nan, math.nan)  # no interval stays no interval
    assert math.isnan(lo) and math.isnan(hi)
    assert enclose(math.nan, 1.0, 2.0) == (1.0, 2.0)
