"""The benchmark's tables as CSV text: the columns of ``episodes.csv``, ``critical.csv``, ``summary.csv`` and
``thresholds.csv`` (documented in :mod:`navgame.bench.sweep`), the per-cell summary, the threshold fits, the
per-start critical-ratio statistics and the decomposition of the failures into collisions and timeouts."""

from __future__ import annotations

import csv
import hashlib
import io
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from navgame.bench.config import BenchConfig
from navgame.bench.critical import CriticalRatios, Status
from navgame.bench.critical_stats import dkw_epsilon, intervals_agree, median_threshold
from navgame.bench.stats import ALWAYS, CROSSED, NEVER, ThresholdFit, fit_threshold, wilson_interval
from navgame.game.rollout import Episodes
from navgame.sim import CAPTURE, OUTCOME_NAMES

__all__ = [
    "EPISODE_COLUMNS",
    "CRITICAL_COLUMNS",
    "SUMMARY_COLUMNS",
    "THRESHOLD_COLUMNS",
    "fmt_float",
    "csv_text",
    "parse_rows",
    "episode_rows",
    "failure_shares",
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
CRITICAL_COLUMNS = [
    "controller", "adversary", "scenario", "episode", "seed", "status", "lower", "upper", "estimate",
    "evaluations",
]  # fmt: skip
THRESHOLD_COLUMNS = [
    "controller", "adversary", "scenario", "episodes", "ratio_min", "ratio_max", "status", "threshold",
    "ci_low", "ci_high", "slope", "note",
    "failures", "collision_share", "timeout_share",
    "failures_below", "collision_share_below", "timeout_share_below",
    "starts", "n_always", "n_never", "n_nonmonotone", "critical_status", "critical_median", "critical_lo",
    "critical_hi", "dkw_eps", "intervals_agree", "critical_episodes",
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


def episode_rows(
    controller: str,
    adversary: str,
    scenario: str,
    ratios: NDArray[np.float64],
    episodes: NDArray[np.int64],
    ep: Episodes,
) -> list[list[object]]:
    """``EPISODE_COLUMNS`` rows of the episodes ``ep`` (world ``b`` ran episode ``episodes[b]`` at
    ``ratios[b]``)."""
    rows: list[list[object]] = []
    for b in range(len(ep)):
        oc = int(ep.outcome[b])
        ttc = fmt_float(ep.t[b]) if oc == CAPTURE else "nan"
        ends = [fmt_float(ep.min_clearance[b]), fmt_float(ep.phi[b])]
        cell = [controller, adversary, scenario, fmt_float(ratios[b])]
        rows.append(
            [*cell, int(episodes[b]), int(ep.seeds[b]), OUTCOME_NAMES[oc], int(ep.steps[b]), ttc, *ends]
        )
    return rows


def failure_shares(
    ratios: Sequence[float], collisions: Sequence[int], timeouts: Sequence[int], below: float
) -> tuple[tuple[int, float, float], tuple[int, float, float]]:
    """How the failures split into collisions and timeouts, overall and at the ratios ``< below``.

    ``collisions[i]``, ``timeouts[i]`` are the counts at ``ratios[i]``. Returns ``(failures, collision share,
    timeout share)`` over every ratio, then over the ratios below ``below`` (``inf``: every ratio; ``0``:
    none); a share is NaN without failures.
    """

    def split(keep: list[bool]) -> tuple[int, float, float]:
        c = sum(n for n, k in zip(collisions, keep) if k)
        t = sum(n for n, k in zip(timeouts, keep) if k)
        f = c + t
        return f, (c / f if f else math.nan), (t / f if f else math.nan)

    return split([True] * len(ratios)), split([r < below for r in ratios])


def _bootstrap_seed(cfg: BenchConfig, ctrl: str, adv: str, scen: str) -> int:
    """The threshold bootstrap's seed of one (controller, adversary, scenario): fixed by the config."""
    digest = hashlib.sha256(f"{cfg.seed}\0{ctrl}\0{adv}\0{scen}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def _critical_fields(
    cfg: BenchConfig, rows: list[list[str]], captured: NDArray[np.float64], fit: ThresholdFit
) -> tuple[list[str], float]:
    """The per-start fields of a thresholds row from its ``critical.csv`` rows and probe outcomes
    ``captured`` (P ratios, N starts), and the median critical ratio as a headline threshold (``0``: always
    captures, ``inf``: never)."""
    assert cfg.critical is not None
    col = {c: i for i, c in enumerate(CRITICAL_COLUMNS)}
    rows = sorted(rows, key=lambda r: int(r[col["episode"]]))
    if [int(r[col["episode"]]) for r in rows] != list(range(cfg.episodes)):
        raise RuntimeError(
            f"critical rows of {rows[0][:3] if rows else '?'}: expected starts 0..{cfg.episodes - 1}"
        )
    num = {k: np.array([float(r[col[k]]) for r in rows]) for k in ("lower", "upper", "estimate")}
    st = cfg.critical
    cr = CriticalRatios(
        seeds=np.array([int(r[col["seed"]]) for r in rows], np.int64),
        lower=num["lower"],
        upper=num["upper"],
        estimate=num["estimate"],
        status=np.array([Status[r[col["status"]]] for r in rows], np.int8),
        grid=np.asarray(cfg.speed_ratios, np.float64),
        grid_captured=captured.T.astype(bool),
        lo=st.ratio_min,
        hi=st.ratio_max,
        rtol=st.rtol,
        episodes=sum(int(r[col["evaluations"]]) for r in rows),
        calls=0,
    )
    est = median_threshold(cr)
    try:
        agree = str(intervals_agree(est, fit))
    except ValueError:  # a grid fit without an interval (bootstrap = 0)
        agree = ""
    counts = [cr.n, est.n_always, est.n_never, est.n_nonmonotone]
    vals = [fmt_float(v) for v in (est.threshold, est.ci_low, est.ci_high, dkw_epsilon(cr.n))]
    head = {CROSSED: est.threshold, ALWAYS: 0.0, NEVER: math.inf}[est.status]
    return [*map(str, counts), est.status, *vals, agree, str(cr.episodes)], head


def compute_tables(
    cfg: BenchConfig, rows: list[list[str]], critical_rows: list[list[str]] | None = None
) -> tuple[list[list[str]], list[list[str]]]:
    """Summary rows and threshold rows (as CSV fields) from episode rows (``EPISODE_COLUMNS``) and, in
    critical mode, the per-start rows (``CRITICAL_COLUMNS``).

    The threshold of a (controller, adversary, scenario) is fitted on its (ratios x starts) capture matrix:
    episode ``e`` is the same start at every ratio, so the bootstrap resamples starts
    (:func:`navgame.bench.stats.fit_threshold`). In critical mode the per-start fields come from
    :func:`navgame.bench.critical_stats.median_threshold` and the failure decomposition "below the threshold"
    uses the median critical ratio; in grid mode, the fitted threshold.
    """
    col = {c: i for i, c in enumerate(EPISODE_COLUMNS)}
    groups: dict[tuple[str, str, str, float], list[list[str]]] = {}
    for r in rows:
        key = (r[col["controller"]], r[col["adversary"]], r[col["scenario"]], float(r[col["speed_ratio"]]))
        groups.setdefault(key, []).append(r)
    crit: dict[tuple[str, str, str], list[list[str]]] = {}
    for r in critical_rows or []:
        crit.setdefault((r[0], r[1], r[2]), []).append(r)
    summary: list[list[str]] = []
    thresholds: list[list[str]] = []
    for ci, ai, si in cfg.groups():
        scen = cfg.scenarios[si]
        ctrl, adv = cfg.spec("controller", ci, scen), cfg.spec("adversary", ai, scen)
        captured = np.zeros((len(cfg.speed_ratios), cfg.episodes))
        fails: list[list[int]] = [[], []]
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
            fails[0].append(counts[1])
            fails[1].append(counts[2])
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
        head = {CROSSED: fit.threshold, ALWAYS: 0.0, NEVER: math.inf}[fit.status]
        per_start = [""] * 11
        if cfg.mode == "critical":
            per_start, head = _critical_fields(cfg, crit.get((ctrl, adv, scen), []), captured, fit)
        shares = failure_shares(cfg.speed_ratios, fails[0], fails[1], head)
        dec = [f"{x}" if isinstance(x, int) else fmt_float(x) for part in shares for x in part]
        thresholds.append(
            [ctrl, adv, scen, str(fit.episodes), *span, fit.status, *est, fit.note, *dec, *per_start]
        )
    return summary, thresholds
