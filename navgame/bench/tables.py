"""The benchmark's tables as CSV text: the columns of ``episodes.csv``, ``summary.csv`` and ``thresholds.csv``
(documented in :mod:`navgame.bench.sweep`), the per-cell summary and the threshold fits."""

from __future__ import annotations

import csv
import hashlib
import io
import math
from collections.abc import Sequence

import numpy as np

from navgame.bench.config import BenchConfig
from navgame.bench.stats import fit_threshold, wilson_interval

__all__ = [
    "EPISODE_COLUMNS",
    "SUMMARY_COLUMNS",
    "THRESHOLD_COLUMNS",
    "fmt_float",
    "csv_text",
    "parse_rows",
    "compute_tables",
]

EPISODE_COLUMNS = [
    "controller", "adversary", "scenario", "speed_ratio", "episode", "seed", "outcome", "steps",
    "time_to_capture", "min_clearance", "final_phi",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "controller", "adversary", "scenario", "speed_ratio", "episodes", "captures", "collisions", "timeouts",
    "capture_rate", "capture_lo", "capture_hi", "collision_rate", "collision_lo", "collision_hi",
    "timeout_rate", "timeout_lo", "timeout_hi", "median_time_to_capture",
]  # fmt: skip
THRESHOLD_COLUMNS = [
    "controller", "adversary", "scenario", "episodes", "ratio_min", "ratio_max", "status", "threshold",
    "ci_low", "ci_high", "slope", "note",
]  # fmt: skip


def fmt_float(x: float) -> str:
    """A float as the tables write it: ``repr`` (round-trips exactly; ``nan``, ``inf``)."""
    return repr(float(x))


def csv_text(header: list[str] | None, rows: Sequence[Sequence[object]]) -> str:
    """CSV text (``\\n`` line ends) of a header row (``None``: none) and rows."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header is not None:
        w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def parse_rows(text: str) -> list[list[str]]:
    """The rows of CSV text as lists of fields."""
    return list(csv.reader(io.StringIO(text)))


def _bootstrap_seed(cfg: BenchConfig, ctrl: str, adv: str, scen: str) -> int:
    """The threshold bootstrap's seed of one (controller, adversary, scenario): fixed by the config."""
    digest = hashlib.sha256(f"{cfg.seed}\0{ctrl}\0{adv}\0{scen}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def compute_tables(cfg: BenchConfig, rows: list[list[str]]) -> tuple[list[list[str]], list[list[str]]]:
    """Summary rows and threshold rows (as CSV fields) from episode rows (``EPISODE_COLUMNS``).

    The threshold of a (controller, adversary, scenario) is fitted on its (ratios x starts) capture matrix:
    episode ``e`` is the same start at every ratio, so the bootstrap resamples starts
    (:func:`navgame.bench.stats.fit_threshold`).
    """
    col = {c: i for i, c in enumerate(EPISODE_COLUMNS)}
    groups: dict[tuple[str, str, str, float], list[list[str]]] = {}
    for r in rows:
        key = (r[col["controller"]], r[col["adversary"]], r[col["scenario"]], float(r[col["speed_ratio"]]))
        groups.setdefault(key, []).append(r)
    summary: list[list[str]] = []
    thresholds: list[list[str]] = []
    for ctrl in cfg.controllers:
        for adv in cfg.adversaries:
            for scen in cfg.scenarios:
                captured = np.zeros((len(cfg.speed_ratios), cfg.episodes))
                for ri, ratio in enumerate(cfg.speed_ratios):
                    g = groups.get((ctrl, adv, scen, ratio), [])
                    n = len(g)
                    episodes = sorted(int(r[col["episode"]]) for r in g)
                    if episodes != list(range(cfg.episodes)):
                        raise RuntimeError(
                            f"cell {ctrl}/{adv}/{scen}/{ratio:g} has {n} episodes, expected episodes "
                            f"0..{cfg.episodes - 1} once each"
                        )
                    oc = [r[col["outcome"]] for r in g]
                    counts = [oc.count("capture"), oc.count("collision"), oc.count("timeout")]
                    ttc = [float(r[col["time_to_capture"]]) for r in g if r[col["outcome"]] == "capture"]
                    med = float(np.median(ttc)) if ttc else math.nan
                    lo, hi = wilson_interval(counts, [n] * 3)
                    row = [ctrl, adv, scen, fmt_float(ratio), str(n), *map(str, counts)]
                    for i in range(3):
                        row += [fmt_float(counts[i] / n), fmt_float(lo[i]), fmt_float(hi[i])]
                    row.append(fmt_float(med))
                    summary.append(row)
                    for r in g:
                        captured[ri, int(r[col["episode"]])] = r[col["outcome"]] == "capture"
                seed = _bootstrap_seed(cfg, ctrl, adv, scen)
                fit = fit_threshold(cfg.speed_ratios, captured, n_boot=cfg.bootstrap, seed=seed)
                span = [fmt_float(fit.ratio_min), fmt_float(fit.ratio_max)]
                est = [fmt_float(v) for v in (fit.threshold, fit.ci_low, fit.ci_high, fit.slope)]
                thresholds.append([ctrl, adv, scen, str(fit.episodes), *span, fit.status, *est, fit.note])
    return summary, thresholds
