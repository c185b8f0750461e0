"""The benchmark's plots, drawn from the rows of its tables (``summary.csv``, ``thresholds.csv``).

==========================  ===================================================================================
file                        what it shows
==========================  ===================================================================================
``capture_vs_ratio.png``    capture rate vs speed ratio, a panel per (scenario row, controller column), one line
                            per adversary with its Wilson 95 % band; each crossed threshold as a dashed
                            vertical line in the adversary's colour with its bootstrap interval shaded
``collision_vs_ratio.png``  the collision rate likewise (no threshold markers)
==========================  ===================================================================================

Rows are plain ``dict[str, str]`` as :class:`csv.DictReader` reads them (``navgame plot DIR`` reads them with
:func:`navgame.bench.files.read_tables`). matplotlib is imported when a plot is drawn.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

__all__ = ["grid_plot", "draw_bench_plots"]


def _num(text: str) -> float:
    """A table field as a float (NaN if it is not a number)."""
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def grid_plot(
    summary: list[dict[str, str]],
    thresholds: list[dict[str, str]] | None,
    metric: str,
    ylabel: str,
    path: Path,
) -> None:
    """Draw ``metric``'s rate (``capture``, ``collision``, ``timeout``) vs speed ratio into the PNG ``path``.

    ``summary`` are the rows of ``summary.csv``: a panel per (scenario row, controller column), one line per
    adversary with its Wilson band. With ``thresholds`` (rows of ``thresholds.csv``), each crossed threshold
    is a dashed vertical line in the adversary's colour with its bootstrap interval shaded.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    colors = plt.get_cmap("tab10")
    ratios = sorted({_num(r["speed_ratio"]) for r in summary})
    xmin, xmax = ratios[0], ratios[-1]
    pad = 0.04 * (xmax - xmin) if xmax > xmin else 0.1
    fig, axes = plt.subplots(
        len(scen),
        len(ctrl),
        figsize=(3.3 * len(ctrl) + 1.8, 2.7 * len(scen) + 0.6),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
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
                rows.sort(key=lambda r: _num(r["speed_ratio"]))
                x = [_num(r["speed_ratio"]) for r in rows]
                y = [_num(r[f"{metric}_rate"]) for r in rows]
                lo = [_num(r[f"{metric}_lo"]) for r in rows]
                hi = [_num(r[f"{metric}_hi"]) for r in rows]
                col = colors(k % 10)
                ax.plot(x, y, "o-", color=col, ms=3, lw=1.4, label=a)
                ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0)
                t = thr.get((c, a, s))
                if t is not None and t["status"] == "crossed" and math.isfinite(_num(t["threshold"])):
                    tv = _num(t["threshold"])
                    if xmin - pad <= tv <= xmax + pad:
                        ax.axvline(tv, color=col, ls="--", lw=1.0)
                    cl, ch = _num(t["ci_low"]), _num(t["ci_high"])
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
    fig.legend(
        handles, labels, loc="center right", fontsize=8, title="adversary", title_fontsize=8, frameon=False
    )
    title = f"{ylabel} vs speed ratio (Wilson 95% bands"
    title += "; dashed: capture-failure threshold, shaded: its 95% CI)" if thresholds is not None else ")"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / fig.get_figwidth(), 0.97))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def draw_bench_plots(
    out: Path, summary: list[dict[str, str]], thresholds: list[dict[str, str]]
) -> list[Path]:
    """Write ``capture_vs_ratio.png`` and ``collision_vs_ratio.png`` into ``out``; returns their paths."""
    cap = Path(out) / "capture_vs_ratio.png"
    col = Path(out) / "collision_vs_ratio.png"
    grid_plot(summary, thresholds, "capture", "capture rate", cap)
    grid_plot(summary, None, "collision", "collision rate", col)
    return [cap, col]
