"""``report.md``: one page per benchmark output DIR, from its tables and ``meta.json``.

The page holds the run metadata, the two plots (``capture_vs_ratio.png``, ``collision_vs_ratio.png``, drawn by
:mod:`navgame.viz.bench_plots`), the thresholds table (a row per scenario and controller, a column per
adversary) and the capture / collision rates by speed ratio. :func:`threshold_lines` gives the thresholds as
terminal text.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from navgame.bench.files import atomic_write, read_csv

__all__ = ["report_markdown", "write_report", "threshold_text", "threshold_lines"]


def _unique(vals: list[str]) -> list[str]:
    return list(dict.fromkeys(vals))


def _f(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def threshold_text(t: dict[str, str]) -> str:
    """A ``thresholds.csv`` row in words: ``2.24 [2.00, 2.50]`` or ``not reached (...)``."""
    st = t["status"]
    if st != "crossed":
        bound = f"< {_f(t['ratio_min']):g}" if st == "always captures" else f"> {_f(t['ratio_max']):g}"
        return f"not reached ({st}: threshold {bound})"
    lo, hi = _f(t["ci_low"]), _f(t["ci_high"])
    los = f"{lo:.2f}" if lo > 0 else f"<{_f(t['ratio_min']):g}"
    his = f"{hi:.2f}" if math.isfinite(hi) else f">{_f(t['ratio_max']):g}"
    return f"{_f(t['threshold']):.2f} [{los}, {his}]"


def _thr_short(t: dict[str, str]) -> str:
    st = t["status"]
    if st == "always captures":
        return f"always (< {_f(t['ratio_min']):g})"
    if st == "never captures":
        return f"never (> {_f(t['ratio_max']):g})"
    return threshold_text(t)


def threshold_lines(out: Path) -> list[str]:
    """One line of text per threshold of the output DIR ``out`` (for the terminal)."""
    th = read_csv(Path(out) / "thresholds.csv")
    lines = ["capture-failure threshold (speed ratio where capture probability = 50%, 95% CI):"]
    for t in th:
        lines.append(
            f"  {t['scenario']:<10s} {t['controller']:<16s} {t['adversary']:<24s} {threshold_text(t)}"
        )
    return lines


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")
    out = ["| " + " | ".join(map(esc, header)) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return "\n".join(out)


def report_markdown(
    out: Path, summary: list[dict[str, str]], th: list[dict[str, str]], meta: dict[str, Any]
) -> str:
    """``report.md`` of the output DIR ``out``: run metadata, both plots, the thresholds and the rates."""
    name = meta.get("name", out.name)
    lines = [f"# navgame bench: {name}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    ratios = sorted({_f(r["speed_ratio"]) for r in summary})
    n_eps = _unique([r["episodes"] for r in summary])
    inv = meta.get("invocations", [])
    wall = sum(_f(str(i.get("wall_s", "nan"))) for i in inv) if inv else math.nan
    v = meta.get("versions", {})
    meta_rows = [
        ["cells", f"{len(summary)} (episodes per cell: {', '.join(n_eps)})"],
        ["speed ratios", ", ".join(f"{r:g}" for r in ratios)],
        ["episodes", str(meta.get("episodes_total", sum(int(r["episodes"]) for r in summary)))],
    ]
    if meta.get("benchmark_version"):
        meta_rows.append(["benchmark version", str(meta["benchmark_version"])])
    if meta:
        seeds = meta.get("seeds", {})
        meta_rows += [
            ["seeds", str(seeds.get("rule", ""))],
            ["wall time", f"{wall:.1f} s over {len(inv)} invocation(s)" if inv else "?"],
            ["episodes/s", str(meta.get("episodes_per_s"))],
            ["fingerprint", str(meta.get("fingerprint"))],
            ["versions", ", ".join(f"{k} {val}" for k, val in v.items())],
        ]
        if inv:
            meta_rows.append(["command", f"`{inv[-1].get('command', '')}`"])
    else:
        meta_rows.append(["metadata", "meta.json not found"])
    lines += ["## Run", "", _md_table(["", ""], meta_rows), ""]
    lines += [
        "## Capture rate",
        "",
        "![capture rate vs speed ratio](capture_vs_ratio.png)",
        "",
        "## Collision rate",
        "",
        "![collision rate vs speed ratio](collision_vs_ratio.png)",
        "",
        "## Capture-failure thresholds",
        "",
        "Speed ratio at which the capture probability crosses 50 %: maximum-likelihood logistic fit in "
        "log(speed ratio) over every episode, 95 % percentile bootstrap interval (starts resampled, the same "
        "set at every ratio). *Not reached*: every ratio above 50 % (always captures) or below (never captures).",
        "",
    ]
    advs = _unique([t["adversary"] for t in th])
    tp: dict[tuple[str, str], dict[str, str]] = {}
    notes = []
    for t in th:
        tp.setdefault((t["scenario"], t["controller"]), {})[t["adversary"]] = _thr_short(t)
        if t["status"] == "crossed" and t.get("note"):
            notes.append(f"- {t['scenario']} / {t['controller']} / {t['adversary']}: {t['note']}")
    so = {v: i for i, v in enumerate(_unique([t["scenario"] for t in th]))}
    trows = [
        [s, c, *(d.get(a, "") for a in advs)] for (s, c), d in sorted(tp.items(), key=lambda kv: so[kv[0][0]])
    ]
    lines += [_md_table(["scenario", "controller", *advs], trows), ""]
    lines += [
        "Entries: threshold [95% CI]; *always* = captures at every ratio (threshold below the smallest), "
        "*never* = below 50 % at every ratio (threshold above the largest).",
        "",
    ]
    if notes:
        lines += ["Notes:", "", *notes, ""]
    # capture / collision rates pivot: one row per (scenario, controller, adversary), a column per ratio
    lines += [
        "## Capture / collision rate (%) by speed ratio",
        "",
        "Each cell: capture % / collision % (Wilson intervals in summary.csv).",
        "",
    ]
    piv: dict[tuple[str, str, str], dict[float, str]] = {}
    for r in summary:
        key = (r["scenario"], r["controller"], r["adversary"])
        cap, col = 100 * _f(r["capture_rate"]), 100 * _f(r["collision_rate"])
        piv.setdefault(key, {})[_f(r["speed_ratio"])] = f"{cap:.0f}/{col:.0f}"
    sidx = {v: i for i, v in enumerate(_unique([r["scenario"] for r in summary]))}
    prow = [
        [*k, *(d.get(x, "") for x in ratios)] for k, d in sorted(piv.items(), key=lambda kv: sidx[kv[0][0]])
    ]
    lines += [_md_table(["scenario", "controller", "adversary", *(f"{x:g}" for x in ratios)], prow), ""]
    lines += [
        "Files: `episodes.csv` (one row per episode), `summary.csv` (per cell, Wilson intervals, median "
        "time to capture), `thresholds.csv`, `meta.json`. Column definitions: `navgame.bench.sweep` module "
        "docstring.",
        "",
    ]
    return "\n".join(lines)


def write_report(
    out: Path, summary: list[dict[str, str]], th: list[dict[str, str]], meta: dict[str, Any]
) -> Path:
    """Write ``out/report.md`` (atomically) from the rows of ``summary.csv``, ``thresholds.csv`` and
    ``meta.json`` (:func:`navgame.bench.files.read_tables`); returns its path."""
    path = Path(out) / "report.md"
    atomic_write(path, report_markdown(Path(out), summary, th, meta))
    return path
