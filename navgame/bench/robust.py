"""The robust threshold: per (controller, scenario), the largest capture-failure threshold over every adversary.

"Above this speed ratio the robot beat every adversary we have": the robot needs at least the largest of its
adversaries' thresholds. Each adversary's threshold is its *headline* (:func:`headline`): the median
per-start critical ratio in critical mode, the fitted threshold in grid mode. They are ordered

    ``never captures`` (threshold above ``ratio_max``)  >  any crossed value  >  ``always captures``
    (threshold below ``ratio_min``),

crossed values by size; ties keep the first adversary in config order. ``robust.csv`` has one row per
(controller, scenario), in the order of ``thresholds.csv``:

==================  =======================================================================================
column              meaning
==================  =======================================================================================
controller          controller spec (placeholders substituted)
scenario            scenario name
status              the attaining adversary's status: ``crossed``, ``never captures``, ``always captures``
threshold           the largest threshold (NaN unless crossed)
ci_low, ci_high     the attaining adversary's 95 % interval (``never captures``: ``ratio_max``, ``inf``;
                    ``always captures``: ``0``, ``ratio_min`` where the method gives none)
adversary           the adversary attaining it
adversaries         adversaries compared
method              ``critical`` (median per-start critical ratio) or ``grid`` (logistic fit)
==================  =======================================================================================

Works on rows as :class:`csv.DictReader` reads ``thresholds.csv``, so ``navgame plot DIR`` recomputes it.
"""

from __future__ import annotations

import math
from typing import Any

from navgame.bench.stats import enclose

__all__ = ["ROBUST_COLUMNS", "headline", "learned_vs_scripted", "rank", "robust_rows"]

ROBUST_COLUMNS = [
    "controller", "scenario", "status", "threshold", "ci_low", "ci_high", "adversary", "adversaries", "method",
]  # fmt: skip

_STATUS_RANK = {"always captures": 0, "crossed": 1, "never captures": 2}


def _num(text: str | None) -> float:
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def headline(t: dict[str, str]) -> tuple[str, float, float, float, str]:
    """``(status, threshold, ci_low, ci_high, method)`` of a ``thresholds.csv`` row: the per-start median
    where the row has one (critical mode), else the grid fit; a missing interval of a not-reached threshold
    is its open side beyond the range; the interval always contains the threshold
    (:func:`navgame.bench.stats.enclose`)."""
    if t.get("critical_status"):
        st, thr, lo, hi = (t["critical_status"], _num(t["critical_median"]), _num(t["critical_lo"]),
                           _num(t["critical_hi"]))  # fmt: skip
        method = "critical"
    else:
        st, thr, lo, hi = t["status"], _num(t["threshold"]), _num(t["ci_low"]), _num(t["ci_high"])
        method = "grid"
    if st == "never captures" and math.isnan(lo + hi):
        lo, hi = _num(t["ratio_max"]), math.inf
    elif st == "always captures" and math.isnan(lo + hi):
        lo, hi = 0.0, _num(t["ratio_min"])
    lo, hi = enclose(thr, lo, hi)  # a table written before the interval was made to contain its point
    return st, thr, lo, hi, method


def rank(t: dict[str, str]) -> tuple[int, float]:
    """Sort key of a thresholds row's headline: status first (always < crossed < never), then the value."""
    st, thr, _lo, _hi, _m = headline(t)
    return _STATUS_RANK[st], (thr if st == "crossed" else 0.0)


def robust_rows(thresholds: list[dict[str, str]]) -> list[dict[str, str]]:
    """``robust.csv`` rows (``ROBUST_COLUMNS``) from the rows of ``thresholds.csv``."""
    groups: dict[tuple[str, str], list[dict[str, str]]] = {}
    for t in thresholds:
        groups.setdefault((t["controller"], t["scenario"]), []).append(t)
    out = []
    for (ctrl, scen), rows in groups.items():
        best = rows[0]
        for t in rows[1:]:
            if rank(t) > rank(best):
                best = t
        st, thr, lo, hi, method = headline(best)
        out.append(
            {
                "controller": ctrl,
                "scenario": scen,
                "status": st,
                "threshold": repr(thr),
                "ci_low": repr(lo),
                "ci_high": repr(hi),
                "adversary": best["adversary"],
                "adversaries": str(len(rows)),
                "method": method,
            }
        )
    return out


def learned_vs_scripted(th: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Per (controller, scenario) with both kinds of adversary: the robust threshold over the learned
    adversaries (``ppo:`` specs) and over the scripted ones, and whether the learned one is at least as high
    (``learned_matches``: its threshold's rank, :func:`navgame.bench.robust.rank`, is not below; or the two
    95 % intervals overlap)."""
    learned = {(r["controller"], r["scenario"]): r for r in robust_rows([t for t in th if _is_learned(t)])}
    scripted = {
        (r["controller"], r["scenario"]): r for r in robust_rows([t for t in th if not _is_learned(t)])
    }
    out = []
    for key, s in scripted.items():
        if key not in learned:
            continue
        lr = learned[key]
        at_least = rank(lr) >= rank(s)
        overlap = _num(lr["ci_high"]) >= _num(s["ci_low"]) and _num(s["ci_high"]) >= _num(lr["ci_low"])
        out.append({"controller": key[0], "scenario": key[1], "learned": lr, "scripted": s,
                    "learned_matches": "yes" if at_least else ("within CI" if overlap else "no")})  # fmt: skip
    return out


def _is_learned(t: dict[str, str]) -> bool:
    return t["adversary"].startswith("ppo:")
