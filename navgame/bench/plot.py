"""``navgame plot DIR``: redraw a benchmark's plots and report from its CSVs alone.

Reads ``DIR/summary.csv`` and ``DIR/thresholds.csv`` (and ``DIR/meta.json`` for the run metadata, if it is
there) as written by :mod:`navgame.bench.sweep`, and writes

* ``capture_vs_ratio.png``: capture rate vs speed ratio, a panel per (scenario row, controller column), one
  line per adversary with its Wilson 95 % band; each crossed threshold as a dashed vertical line in the
  adversary's colour with its bootstrap interval shaded;
* ``collision_vs_ratio.png``: the collision rate likewise (no threshold markers);
* ``report.md``: one page with both plots, the thresholds table, the capture-rate table and run metadata.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
from pathlib import Path
from typing import Any

__all__ = ["render", "read_csv", "threshold_lines", "add_arguments", "run"]


def read_csv(path: Path) -> list[dict[str, str]]:
    """Rows of a CSV file as dicts (a clear error if it is missing)."""
    if not path.is_file():
        raise FileNotFoundError(
            f"{str(path)!r} not found: is {str(path.parent)!r} a `navgame bench` output DIR?"
        )
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _unique(vals: list[str]) -> list[str]:
    return list(dict.fromkeys(vals))


def _f(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def _grid_plot(
    summary: list[dict[str, str]],
    thresholds: list[dict[str, str]] | None,
    metric: str,
    ylabel: str,
    path: Path,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = _unique([r["scenario"] for r in summary])
    ctrl = _unique([r["controller"] for r in summary])
    advs = _unique([r["adversary"] for r in summary])
    colors = plt.get_cmap("tab10")
    ratios = sorted({_f(r["speed_ratio"]) for r in summary})
    xmin, xmax = ratios[0], ratios[-1]
    pad = 0.04 * (xmax - xmin) if xmax > xmin else 0.1
    fig, axes = plt.subplots(len(scen), len(ctrl), figsize=(3.3 * len(ctrl) + 1.8, 2.7 * len(scen) + 0.6),
                             squeeze=False, sharex=True, sharey=True)  # fmt: skip
    thr = {(t["controller"], t["adversary"], t["scenario"]): t for t in (thresholds or [])}
    for i, s in enumerate(scen):
        for j, c in enumerate(ctrl):
            ax = axes[i][j]
            for k, a in enumerate(advs):
                rows = [
                    r for r in summary if r["scenario"] == s and r["controller"] == c and r["adversary"] == a
                ]
                if not rows:
                    continue
                rows.sort(key=lambda r: _f(r["speed_ratio"]))
                x = [_f(r["speed_ratio"]) for r in rows]
                y = [_f(r[f"{metric}_rate"]) for r in rows]
                lo = [_f(r[f"{metric}_lo"]) for r in rows]
                hi = [_f(r[f"{metric}_hi"]) for r in rows]
                col = colors(k % 10)
                ax.plot(x, y, "o-", color=col, ms=3, lw=1.4, label=a)
                ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0)
                t = thr.get((c, a, s))
                if t is not None and t["status"] == "crossed" and math.isfinite(_f(t["threshold"])):
                    tv = _f(t["threshold"])
                    if xmin - pad <= tv <= xmax + pad:
                        ax.axvline(tv, color=col, ls="--", lw=1.0)
                    cl, ch = _f(t["ci_low"]), _f(t["ci_high"])
                    if math.isfinite(cl) or math.isfinite(ch):
                        cl = max(cl if math.isfinite(cl) else xmin - pad, xmin - pad)
                        ch = min(ch if math.isfinite(ch) else xmax + pad, xmax + pad)
                        if ch > cl:
                            ax.axvspan(cl, ch, color=col, alpha=0.10, lw=0)
            if metric == "capture":
                ax.axhline(0.5, color="0.6", lw=0.7, ls=":")
            ax.set_xlim(xmin - pad, xmax + pad)
            ax.set_ylim(-0.03, 1.03)
            ax.grid(alpha=0.25)
            if i == 0:
                ax.set_title(c, fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{s}\n{ylabel}", fontsize=9)
            if i == len(scen) - 1:
                ax.set_xlabel("speed ratio v_robot / v_obstacle", fontsize=9)
            ax.tick_params(labelsize=8)
    handles, labels = axes[0][0].get_legend_handles_labels()
    for row in axes:
        for ax in row:
            h, lab = ax.get_legend_handles_labels()
            for hh, ll in zip(h, lab):
                if ll not in labels:
                    handles.append(hh)
                    labels.append(ll)
    fig.legend(handles, labels, loc="center right", fontsize=8, title="adversary", title_fontsize=8,
               frameon=False)  # fmt: skip
    title = f"{ylabel} vs speed ratio (Wilson 95% bands"
    title += "; dashed: capture-failure threshold, shaded: its 95% CI)" if thresholds is not None else ")"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / fig.get_figwidth(), 0.97))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _thr_text(t: dict[str, str]) -> str:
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
    return _thr_text(t)


def threshold_lines(out: Path) -> list[str]:
    """One line of text per threshold (for the terminal)."""
    th = read_csv(Path(out) / "thresholds.csv")
    lines = ["capture-failure threshold (speed ratio where capture probability = 50%, 95% CI):"]
    for t in th:
        lines.append(f"  {t['scenario']:<10s} {t['controller']:<16s} {t['adversary']:<24s} {_thr_text(t)}")
    return lines


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")
    out = ["| " + " | ".join(map(esc, header)) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return "\n".join(out)


def _report(out: Path, summary: list[dict[str, str]], th: list[dict[str, str]], meta: dict[str, Any]) -> str:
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
        "log(speed ratio) over every episode, 95 % percentile bootstrap interval (episodes resampled within "
        "each ratio). *Not reached*: every ratio above 50 % (always captures) or below (never captures).",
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
    lines += ["Entries: threshold [95% CI]; *always* = captures at every ratio (threshold below the smallest), "
              "*never* = below 50 % at every ratio (threshold above the largest).", ""]  # fmt: skip
    if notes:
        lines += ["Notes:", "", *notes, ""]
    # capture / collision rates pivot: one row per (scenario, controller, adversary), a column per ratio
    lines += ["## Capture / collision rate (%) by speed ratio", "",
              "Each cell: capture % / collision % (Wilson intervals in summary.csv).", ""]  # fmt: skip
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
    lines += ["Files: `episodes.csv` (one row per episode), `summary.csv` (per cell, Wilson intervals, median "
              "time to capture), `thresholds.csv`, `meta.json`. Column definitions: `navgame.bench.sweep` module "
              "docstring.", ""]  # fmt: skip
    return "\n".join(lines)


def render(out: str | os.PathLike[str]) -> list[Path]:
    """Write the two PNGs and ``report.md`` into ``out`` from its CSVs; returns the paths written."""
    outp = Path(out)
    if not outp.is_dir():
        raise FileNotFoundError(f"{str(outp)!r} is not a directory; pass a `navgame bench` output DIR")
    summary = read_csv(outp / "summary.csv")
    th = read_csv(outp / "thresholds.csv")
    if not summary:
        raise ValueError(f"{str(outp / 'summary.csv')!r} has no rows")
    meta: dict[str, Any] = {}
    if (outp / "meta.json").is_file():
        try:
            meta = json.loads((outp / "meta.json").read_text())
        except json.JSONDecodeError:
            meta = {}
    cap = outp / "capture_vs_ratio.png"
    col = outp / "collision_vs_ratio.png"
    _grid_plot(summary, th, "capture", "capture rate", cap)
    _grid_plot(summary, None, "collision", "collision rate", col)
    rep = outp / "report.md"
    tmp = rep.with_name(f".report.md.{os.getpid()}.tmp")
    tmp.write_text(_report(outp, summary, th, meta))
    os.replace(tmp, rep)
    return [cap, col, rep]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame plot``."""
    p.add_argument("dir", metavar="DIR", help="output directory of `navgame bench` (holds summary.csv)")


def run(args: argparse.Namespace) -> int:
    """``navgame plot DIR``."""
    paths = render(args.dir)
    for p in paths:
        print(p)
    return 0
