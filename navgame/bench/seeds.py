"""Results across training seeds: one row per *variant* (controllers or adversaries that differ only in the
``seed-N`` part of their spec, as ``navgame train-robot --seeds 0-4 --out DIR`` names them), with the
interquartile mean and a bootstrap interval across seeds (the conventions of rliable, Agarwal et al. 2021).

``seeds.csv`` (written by :func:`navgame.bench.sweep.run_sweep` when a suite lists several seeds of a variant):

=====================  =====================================================================================
column                 meaning
=====================  =====================================================================================
role                   ``controller`` or ``adversary``: which side of the suite the seeds are
variant                the spec with ``seed-N`` replaced by ``seed-*``
scenario               the scenario
against                the other side: ``every adversary`` for controllers, the controller for adversaries
seeds                  the seeds found (``0 1 2 3 4``)
metric                 ``capture_rate`` / ``collision_rate`` (pooled per seed over the cells at speed ratios
                       ``>= 1`` against ``against``), ``robust_threshold`` (controllers: the largest threshold
                       over the adversaries) or ``threshold`` (adversaries: the robot's threshold against it),
                       with ``never captures`` as ``inf`` (beyond the sweep) and ``always`` as ``0``
iqm                    the interquartile mean across seeds (``scipy.stats.trim_mean(x, 0.25)``: the mean of
                       the middle half; with 5 seeds the middle 3)
ci_low, ci_high        the 95 % percentile bootstrap interval of the IQM over seeds resampled with
                       replacement (2,000 resamples, seeded)
median, min, max       across seeds
per_seed               each seed's value, in seed order
=====================  =====================================================================================

With few seeds the interval is wide by design: it is what five runs can say about the training recipe.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import trim_mean

from navgame.bench.robust import headline
from navgame.bench.stats import enclose

__all__ = ["SEED_COLUMNS", "seed_variant", "iqm", "bootstrap_iqm", "seed_rows"]

SEED_COLUMNS = [
    "role",
    "variant",
    "scenario",
    "against",
    "seeds",
    "metric",
    "iqm",
    "ci_low",
    "ci_high",
    "median",
    "min",
    "max",
    "per_seed",
]

_SEED = re.compile(r"seed-(\d+)")


def seed_variant(spec: str) -> tuple[str, int] | None:
    """``"ppo:runs/r/seed-3/model.zip"`` -> ``("ppo:runs/r/seed-*/model.zip", 3)``; None without a seed part."""
    found = list(_SEED.finditer(spec))
    if not found:
        return None
    last = found[-1]
    return spec[: last.start()] + "seed-*" + spec[last.end() :], int(last.group(1))


def iqm(values: ArrayLike) -> float:
    """The interquartile mean (the mean of the middle 50 %); ``inf`` where the middle holds an ``inf``."""
    x = np.sort(np.asarray(values, np.float64))
    if not np.isinf(x).any():
        return float(trim_mean(x, 0.25))
    cut = int(0.25 * len(x))  # trim_mean's rule, applied by hand: it would turn inf - inf into nan
    mid = x[cut : len(x) - cut]
    return float(np.inf) if np.isposinf(mid).any() else float(np.mean(mid))


def bootstrap_iqm(values: ArrayLike, reps: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % percentile interval of the IQM over seeds resampled with replacement, widened to contain the IQM
    of ``values`` itself (:func:`navgame.bench.stats.enclose`)."""
    x = np.asarray(values, np.float64)
    if len(x) < 2:
        return float("nan"), float("nan")
    gen = np.random.default_rng(seed)
    stats = np.array([iqm(x[gen.integers(0, len(x), len(x))]) for _ in range(reps)])
    lo, hi = np.quantile(stats, [0.025, 0.975], method="inverted_cdf")  # no interpolation: inf stays inf
    return enclose(iqm(x), float(lo), float(hi))


def _threshold_value(t: dict[str, str]) -> float:
    """A thresholds or robust row's threshold as a number: ``never captures`` -> inf, ``always`` -> 0."""
    status, thr, _lo, _hi, _method = headline(t)
    if status == "never captures":
        return math.inf
    if status == "always captures":
        return 0.0
    return float(thr)


def seed_rows(
    summary: Sequence[dict[str, str]],
    thresholds: Sequence[dict[str, str]],
    robust: Sequence[dict[str, str]],
    min_ratio: float = 1.0,
) -> list[dict[str, str]]:
    """Rows of ``seeds.csv`` (module docstring) from the suite's summary, thresholds and robust rows; variants
    with fewer than two seeds are left out."""
    # (role, variant, scenario, against) -> seed -> [captures, collisions, episodes] and threshold
    rates: dict[tuple[str, str, str, str], dict[int, list[int]]] = defaultdict(
        lambda: defaultdict(lambda: [0, 0, 0])
    )
    thr: dict[tuple[str, str, str, str], dict[int, float]] = defaultdict(dict)
    for r in summary:
        if float(r["speed_ratio"]) < min_ratio:
            continue
        for role, against in (("controller", "every adversary"), ("adversary", r["controller"])):
            sv = seed_variant(r[role])
            if sv is not None:
                acc = rates[(role, sv[0], r["scenario"], against)][sv[1]]
                acc[0] += int(r["captures"])
                acc[1] += int(r["collisions"])
                acc[2] += int(r["episodes"])
    for r in robust:
        sv = seed_variant(r["controller"])
        if sv is not None:
            thr[("controller", sv[0], r["scenario"], "every adversary")][sv[1]] = _threshold_value(r)
    for t in thresholds:
        sv = seed_variant(t["adversary"])
        if sv is not None:
            thr[("adversary", sv[0], t["scenario"], t["controller"])][sv[1]] = _threshold_value(t)
    out: list[dict[str, str]] = []
    for key, per in sorted(rates.items()):
        role, variant, scen, against = key
        seeds = sorted(per)
        if len(seeds) < 2:
            continue
        metrics = {
            "capture_rate": [per[s][0] / max(per[s][2], 1) for s in seeds],
            "collision_rate": [per[s][1] / max(per[s][2], 1) for s in seeds],
        }
        if all(s in thr.get(key, {}) for s in seeds):
            metrics["robust_threshold" if role == "controller" else "threshold"] = [
                thr[key][s] for s in seeds
            ]
        for name, vals in metrics.items():
            lo, hi = bootstrap_iqm(vals)
            out.append(
                {
                    "role": role,
                    "variant": variant,
                    "scenario": scen,
                    "against": against,
                    "seeds": " ".join(map(str, seeds)),
                    "metric": name,
                    "iqm": f"{iqm(vals):.6g}",
                    "ci_low": f"{lo:.6g}",
                    "ci_high": f"{hi:.6g}",
                    "median": f"{float(np.median(vals)):.6g}",
                    "min": f"{min(vals):.6g}",
                    "max": f"{max(vals):.6g}",
                    "per_seed": " ".join(f"{v:.4g}" for v in vals),
                }
            )
    return out
