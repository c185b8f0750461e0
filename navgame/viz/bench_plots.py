"""The benchmark's plots, drawn from the rows of its tables (``summary.csv``, ``thresholds.csv``, ``robust.csv``).

Every figure is drawn in the one style of :mod:`navgame.viz.style`: at print size (:data:`~navgame.viz.style.
FULL_WIDTH` = 7 in wide, fonts of at least 8 pt at that size), each distinct adversary and controller spec in its own colour and marker
(:func:`~navgame.viz.style.identities`: the same in every figure, whatever its position in the config) and
labelled with its options and enough of a model's path to tell two apart (:func:`~navgame.viz.style.labels_of`); the legend below the panels (never on the data); at most :data:`~navgame.viz.style.MAX_COLUMNS`
panel columns; a PNG with a PDF beside it (:func:`~navgame.viz.style.save`).

==============================  ===============================================================================
file (``.png`` and ``.pdf``)    what it shows
==============================  ===============================================================================
``capture_vs_ratio``            capture rate vs speed ratio, a panel per (scenario, controller), one line per
                                adversary (Wilson 95 % intervals as bars, as a band for <= 3 adversaries); each
                                crossed threshold (``thresholds.csv``'s logistic fit on the grid) as a tick on
                                the 50 % line in the adversary's colour, its 95 % interval as a whisker
``collision_vs_ratio``          the collision rate likewise (no threshold markers)
``failure_shares``              the failures by outcome vs speed ratio, pooled over the adversaries: collision
                                rate (dark) and timeout rate (light) stacked, a panel per (scenario, controller)
``crossplay``                   heat maps of the capture rate (%), robots x adversaries, at the ratios nearest
                                2 and 4, a panel per (scenario, ratio)
``robust_threshold``            with ``robust.csv``'s rows: the robust threshold (the largest of a robot's
                                adversaries' thresholds) per robot with its 95 % interval, a panel per scenario,
                                the attaining adversary named in its colour; thresholds beyond the probed range
                                as arrows at its edge
``threshold_vs_k``              with a k sweep (>= 3 navfn controllers differing only in k): the robust
                                threshold vs k (log x) with its interval and its adversary above, the collision
                                rate vs k (every episode, and per adversary) below, a column per scenario
==============================  ===============================================================================

Panels: a row per scenario and a column per controller while there are at most 4 controllers; with more, a row
per controller and a column per scenario (at most 4); a single scenario's controllers, or more than 4 of both,
wrap into rows of at most 4 panels.

Rows are plain ``dict[str, str]`` as :class:`csv.DictReader` reads them (``navgame plot DIR`` reads them with
:func:`navgame.bench.files.read_tables`; the robust rows are ``robust.csv``'s). The robust-threshold figures are :mod:`navgame.viz.robust_plots`, the shared pieces :mod:`navgame.viz.panels`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from navgame.viz import panels, style
from navgame.viz.panels import panel_layout
from navgame.viz.robust_plots import k_sweep_plot, k_sweeps, robust_plot
from navgame.viz.style import label_of

__all__ = [
    "grid_plot",
    "failure_plot",
    "crossplay_plot",
    "robust_plot",
    "k_sweeps",
    "k_sweep_plot",
    "draw_bench_plots",
    "panel_layout",
    "label_of",
    "PLOTS",
]


BAND_MAX = 3
"""With at most this many adversaries in a panel their Wilson intervals are shaded bands, else thin bars."""


def _panel_grid(
    summary: list[dict[str, str]], ylabel: str, legend: list[str]
) -> tuple[Any, dict[tuple[str, str], Any], list[str], list[str], list[str]]:
    """A figure with a panel per (scenario, controller) of ``summary`` laid out by :func:`panel_layout`, shared
    axes, titles and labels set: ``fig, {(scenario, controller): ax}, scenarios, controllers, adversaries``."""
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    names = style.labels_of(ctrl)
    rows, cols, pos, mode = panels.panel_layout(scen, ctrl)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH
    panel_h = min(2.3, max(1.3, 0.75 * width / cols))
    legend_rows = math.ceil(len(legend) / panels.legend_columns(legend, width))
    height = rows * panel_h + 0.45 + 0.16 * legend_rows + 0.25
    fig = panels.figure(width, height)
    axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
    used = set(pos.values())
    for i in range(rows):
        for j in range(cols):
            if (i, j) not in used:
                axes[i][j].set_visible(False)
    out = {}
    for (s, c), (i, j) in pos.items():
        ax = axes[i][j]
        out[(s, c)] = ax
        last = (i + 1, j) not in used
        if last:
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel(panels.RATIO_LABEL)
        if mode == "scenario rows":
            if i == 0:
                ax.set_title(names[c])
            if j == 0:
                ax.set_ylabel(f"{s}\n{ylabel}")
        elif mode == "controller rows":
            if i == 0:
                ax.set_title(s)
            if j == 0:
                ax.set_ylabel(f"{names[c]}\n{ylabel}")
        else:
            ax.set_title(names[c] if len(scen) == 1 else f"{s}: {names[c]}")
            if j == 0:
                ax.set_ylabel(ylabel)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.25, lw=0.5)
    return fig, out, scen, ctrl, advs


def grid_plot(
    summary: list[dict[str, str]],
    thresholds: list[dict[str, str]] | None,
    metric: str,
    ylabel: str,
    path: Path,
) -> list[Path]:
    """Draw ``metric``'s rate (``capture``, ``collision``, ``timeout``) vs speed ratio into the PNG ``path`` and
    a PDF beside it; returns both paths.

    ``summary`` are the rows of ``summary.csv``: a panel per (scenario, controller) (:func:`panel_layout`), one
    line per adversary with its Wilson interval. With ``thresholds`` (rows of ``thresholds.csv``), each crossed
    threshold is a tick on the 50 % line in the adversary's colour, its bootstrap interval a whisker.
    """
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    ids = style.identities("adversary", advs)
    handles = panels.adversary_handles(advs)
    if thresholds is not None:
        handles.append(Line2D([], [], color="0.2", marker="|", ms=7, mew=1.5, lw=0.9,
                              label="threshold, 95% CI"))  # fmt: skip
    labels = [str(h.get_label()) for h in handles]
    with style.context():
        fig, axes, scen, _ctrl, advs = _panel_grid(summary, ylabel, labels)
        ratios = sorted({panels.num(r["speed_ratio"]) for r in summary})
        lo_x, hi_x = ratios[0] / 1.12, ratios[-1] * 1.12
        thr = {(t["controller"], t["adversary"], t["scenario"]): t for t in (thresholds or [])}
        cells: dict[tuple[str, str, str], list[dict[str, str]]] = {}
        for r in summary:
            cells.setdefault((r["scenario"], r["controller"], r["adversary"]), []).append(r)
        for (s, c), ax in axes.items():
            for a in advs:
                rows = sorted(cells.get((s, c, a), []), key=lambda r: panels.num(r["speed_ratio"]))
                if not rows:
                    continue
                x = np.array([panels.num(r["speed_ratio"]) for r in rows])
                y = np.array([panels.num(r[f"{metric}_rate"]) for r in rows])
                lo = np.array([panels.num(r.get(f"{metric}_lo")) for r in rows])
                hi = np.array([panels.num(r.get(f"{metric}_hi")) for r in rows])
                col, marker = ids[a]  # the same pair for an adversary in every figure of the suite
                ax.plot(x, y, color=col, marker=marker, ms=2.8, lw=1.0, label=a,
                        zorder=3)  # fmt: skip
                if np.isfinite(lo).any():
                    if len(advs) <= BAND_MAX:
                        ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0, zorder=1)
                    else:
                        ax.vlines(x, lo, hi, color=col, lw=0.6, alpha=0.55, zorder=2)
                t = thr.get((c, a, s))
                if t is not None and t["status"] == "crossed" and math.isfinite(panels.num(t["threshold"])):
                    tv = panels.num(t["threshold"])
                    cl, ch = panels.num(t.get("ci_low")), panels.num(t.get("ci_high"))
                    cl = min(max(cl if math.isfinite(cl) and cl > 0 else tv, lo_x), tv)
                    ch = max(min(ch if math.isfinite(ch) else tv, hi_x), tv)
                    if lo_x <= tv <= hi_x:
                        ax.errorbar([tv], [0.5], xerr=[[tv - cl], [ch - tv]], color=col, marker="|", ms=7,
                                    mew=1.5, elinewidth=0.9, capsize=0, zorder=4)  # fmt: skip
            if metric == "capture":
                ax.axhline(0.5, color="0.6", lw=0.6, ls=":", zorder=0)
            panels.ratio_axis(ax, ratios)
        leg_cols = panels.legend_columns(labels, fig.get_figwidth())
        fig.legend(handles=handles, loc="outside lower center", ncols=leg_cols, title="adversary")
        bands = "bands" if len(advs) <= BAND_MAX else "bars"
        panels.title(fig, f"{ylabel} vs speed ratio ({bands}: Wilson 95% intervals)", scen)
        return style.save(fig, path)


def failure_plot(summary: list[dict[str, str]], path: Path) -> list[Path]:
    """Draw the failures by outcome vs speed ratio into ``path`` (PNG, and a PDF beside it): per (scenario,
    controller) panel, the collision and timeout rates over every adversary's episodes, stacked (see the module
    docstring); returns the paths."""
    with style.context():
        fig, axes, scen, _ctrl, advs = _panel_grid(
            summary, "fraction of episodes", ["collision", "timeout (blocked)"]
        )
        ratios = sorted({panels.num(r["speed_ratio"]) for r in summary})
        for (s, c), ax in axes.items():
            pooled: dict[float, list[float]] = {}
            for r in summary:
                if (r["scenario"], r["controller"]) != (s, c):
                    continue
                n = panels.num(r.get("episodes"))
                coll, tmo = panels.num(r["collision_rate"]), panels.num(r["timeout_rate"])
                w = n if math.isfinite(n) and n > 0 else 1.0
                acc = pooled.setdefault(panels.num(r["speed_ratio"]), [0.0, 0.0, 0.0])
                acc[0] += w * coll
                acc[1] += w * tmo
                acc[2] += w
            x = np.array(sorted(pooled))
            coll_r = np.array([pooled[v][0] / pooled[v][2] for v in x])
            tmo_r = np.array([pooled[v][1] / pooled[v][2] for v in x])
            ax.fill_between(x, 0, coll_r, color=style.OUTCOME_COLORS["collision"], lw=0, alpha=0.85)
            ax.fill_between(x, coll_r, coll_r + tmo_r, color=style.OUTCOME_COLORS["timeout"], lw=0)
            ax.plot(x, coll_r + tmo_r, color="0.35", lw=0.8)
            panels.ratio_axis(ax, ratios)
        handles = [
            Patch(color=style.OUTCOME_COLORS["collision"], alpha=0.85, label="collision"),
            Patch(color=style.OUTCOME_COLORS["timeout"], label="timeout (blocked)"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=2)
        panels.title(fig, f"failures by outcome, pooled over {len(advs)} adversaries", scen)
        return style.save(fig, path)


def crossplay_plot(
    summary: list[dict[str, str]], path: Path, ratios: tuple[float, ...] = (2.0, 4.0)
) -> list[Path]:
    """Heat maps of the robot's capture rate in % (controllers x adversaries) at the suite's ratios nearest
    ``ratios``, a panel per (scenario, ratio), each cell annotated with its rate: which adversary breaks which
    robot at a glance (dark = the adversary blocks). Two panels a row for up to 10 adversaries, else one;
    writes the PNG ``path`` and a PDF beside it and returns both."""
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    names = style.labels_of([*ctrl, *advs])
    have = sorted({panels.num(r["speed_ratio"]) for r in summary})
    near = list(dict.fromkeys(min(have, key=lambda x: abs(math.log(x / q))) for q in ratios))
    boxes = [(s, q) for s in scen for q in near]
    cols = min(len(boxes), 2 if len(advs) <= 10 else 1)
    rows = math.ceil(len(boxes) / cols)
    ticks_h = 0.075 * max(len(names[a]) for a in advs) * 0.75 + 0.2  # rotated labels, inches
    panel_h = 0.22 * len(ctrl) + 0.35
    height = rows * panel_h + ticks_h + 0.35
    with style.context():
        fig = panels.figure(style.FULL_WIDTH, height)
        axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
        im = None
        for idx, (s, q) in enumerate(boxes):
            i, j = divmod(idx, cols)
            ax = axes[i][j]
            grid = np.full((len(ctrl), len(advs)), np.nan)
            for r in summary:
                if r["scenario"] == s and panels.num(r["speed_ratio"]) == q:
                    grid[ctrl.index(r["controller"]), advs.index(r["adversary"])] = 100 * panels.num(
                        r["capture_rate"]
                    )
            im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto")
            for a in range(len(ctrl)):
                for b in range(len(advs)):
                    if np.isfinite(grid[a, b]):
                        ax.text(b, a, f"{grid[a, b]:.0f}", ha="center", va="center", fontsize=style.MIN_FONT_PT,
                                color="white" if grid[a, b] < 50 else "black")  # fmt: skip
            ax.set_xticks(range(len(advs)), [names[a] for a in advs], rotation=50, ha="right",
                          rotation_mode="anchor")  # fmt: skip
            ax.set_yticks(range(len(ctrl)), [names[c] for c in ctrl])
            ax.tick_params(length=0)
            ax.set_title(f"{s}, speed ratio {q:.3g}")
        for idx in range(len(boxes), rows * cols):
            axes[idx // cols][idx % cols].set_visible(False)
        if im is not None:
            fig.colorbar(im, ax=axes, shrink=0.9, aspect=25, pad=0.01, label="capture rate [%]")
        return style.save(fig, path)


PLOTS = (
    "capture_vs_ratio",
    "collision_vs_ratio",
    "failure_shares",
    "crossplay",
    "robust_threshold",
    "threshold_vs_k",
)
"""The stems of the files :func:`draw_bench_plots` writes (each a ``.png`` and a ``.pdf``)."""


def draw_bench_plots(
    out: Path,
    summary: list[dict[str, str]],
    thresholds: list[dict[str, str]],
    robust: list[dict[str, str]] | None = None,
    *,
    on_error: Callable[[str, Exception], None] | None = None,
) -> list[Path]:
    """Write ``capture_vs_ratio``, ``collision_vs_ratio``, ``failure_shares``, ``crossplay`` and, with the rows
    of ``robust.csv``, ``robust_threshold`` and (for a k sweep) ``threshold_vs_k`` into ``out``, each a PNG
    and a PDF; returns the paths written, PNG first (a stale robust or k-sweep figure is removed when the
    tables no longer hold one).

    With ``on_error``, a figure that fails does not stop the others: its stale files are removed and
    ``on_error(stem, exception)`` is called (without it, the exception propagates)."""
    out = Path(out)
    ratios = [panels.num(r["speed_ratio"]) for r in summary]
    rng = (min(ratios), max(ratios))
    figures: list[tuple[str, Callable[[], list[Path]]]] = [
        ("capture_vs_ratio", lambda: grid_plot(summary, thresholds, "capture", "capture rate",
                                               out / "capture_vs_ratio.png")),
        ("collision_vs_ratio", lambda: grid_plot(summary, None, "collision", "collision rate",
                                                 out / "collision_vs_ratio.png")),
        ("failure_shares", lambda: failure_plot(summary, out / "failure_shares.png")),
        ("crossplay", lambda: crossplay_plot(summary, out / "crossplay.png")),
        ("robust_threshold", lambda: robust_plot(robust or [], rng, out / "robust_threshold.png",
                                                 list(dict.fromkeys(r["adversary"] for r in summary)))),
        ("threshold_vs_k", lambda: k_sweep_plot(summary, robust or [], rng, out / "threshold_vs_k.png")),
    ]  # fmt: skip
    paths: list[Path] = []
    for stem, draw in figures:
        try:
            got = draw()
        except Exception as exc:
            if on_error is None:
                raise
            got = []
            on_error(stem, exc)
        if not got:  # not drawn (no rows for it, or failed): no stale file of an earlier run stays
            for suffix in (".png", ".pdf"):
                (out / f"{stem}{suffix}").unlink(missing_ok=True)
        paths += got
    return paths
