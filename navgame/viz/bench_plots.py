"""The benchmark's plots, drawn from the rows of its tables (``summary.csv``, ``thresholds.csv``, ``robust.csv``).

Every figure is drawn in the one style of :mod:`navgame.viz.style`: at print size (:data:`~navgame.viz.style.
FULL_WIDTH` = 7 in wide, fonts of at least 8 pt at that size), each adversary and controller in its fixed colour
(:func:`~navgame.viz.style.color_of`) and marker (:func:`~navgame.viz.style.marker_of`), whatever its position in
the config; the legend below the panels (never on the data); at most :data:`~navgame.viz.style.MAX_COLUMNS`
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
:func:`navgame.bench.files.read_tables`; the robust rows are ``robust.csv``'s). matplotlib is imported when a
plot is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from navgame import registry
from navgame.viz import style
from navgame.viz.world import agg_figure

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
]

BAND_MAX = 3
"""With at most this many adversaries in a panel their Wilson intervals are shaded bands, else thin bars."""
RATIO_LABEL = r"speed ratio $v_\mathrm{robot}\,/\,v_\mathrm{obstacle}$"
"""The x label of every plot against the speed ratio (dimensionless)."""


def _num(text: str | None) -> float:
    """A table field as a float (NaN if it is not a number)."""
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


GENERIC_MODEL_NAMES = ("model", "best_model")
"""Model file stems that say nothing alone: their label keeps the run directory (``seed-0/model``)."""


def label_of(spec: str) -> str:
    """A spec shortened for a label: model paths to their file's stem (``ppo:runs/a.zip`` -> ``ppo:a``; a
    generic stem keeps its directory, ``ppo:runs/r/seed-0/model.zip`` -> ``ppo:seed-0/model``), options after
    the path kept (``nfsafe:ppo:models/a.zip,layer=0.1`` -> ``nfsafe:ppo:a,layer=0.1``)."""
    if "/" not in spec:
        return spec
    head, slash, tail = spec.rpartition("/")
    name, comma, opts = tail.partition(",")
    stem = name.removesuffix(".zip")
    parts = head.split("/")
    if stem in GENERIC_MODEL_NAMES and len(parts) > 1:
        stem = f"{parts[-1]}/{stem}"
    prefix = parts[0].rpartition(":")[0]
    return f"{prefix}:{stem}{comma}{opts}" if prefix else f"{stem}{comma}{opts}"


def _flat_columns(n: int) -> int:
    """Columns of a grid of ``n`` panels wrapped into rows: 1-3 in a row, 4 as 2 x 2, 5-6 and 9 in rows of 3,
    else rows of :data:`navgame.viz.style.MAX_COLUMNS`."""
    if n <= 3:
        return max(n, 1)
    if n == 4:
        return 2
    if n in (5, 6, 9):
        return 3
    return style.MAX_COLUMNS


def panel_layout(
    scenarios: list[str], controllers: list[str]
) -> tuple[int, int, dict[tuple[str, str], tuple[int, int]], str]:
    """Where each (scenario, controller) panel goes: ``(rows, columns, {(scenario, controller): (row, col)},
    mode)``, at most :data:`navgame.viz.style.MAX_COLUMNS` columns.

    ``mode`` is ``"scenario rows"`` (a row per scenario, a column per controller: <= 4 controllers),
    ``"controller rows"`` (transposed: > 4 controllers, <= 4 scenarios) or ``"wrapped"`` (one scenario, or more
    than 4 of both: the panels in order, wrapped into rows).
    """
    ns, nc = len(scenarios), len(controllers)
    pos: dict[tuple[str, str], tuple[int, int]] = {}
    if ns > 1 and nc <= style.MAX_COLUMNS:
        mode, cols = "scenario rows", nc
        pos = {(s, c): (i, j) for i, s in enumerate(scenarios) for j, c in enumerate(controllers)}
    elif ns > 1 and ns <= style.MAX_COLUMNS:
        mode, cols = "controller rows", ns
        pos = {(s, c): (j, i) for i, s in enumerate(scenarios) for j, c in enumerate(controllers)}
    else:
        cells = [(s, c) for s in scenarios for c in controllers]
        mode, cols = "wrapped", _flat_columns(len(cells))
        pos = {cell: divmod(k, cols) for k, cell in enumerate(cells)}
    rows = 1 + max((r for r, _ in pos.values()), default=0)
    return rows, cols, pos, mode


def _legend_columns(labels: list[str], width: float) -> int:
    """Legend columns that fit ``width`` inches at 8 pt for the longest of ``labels``."""
    longest = max((len(s) for s in labels), default=8)
    per = 0.45 + 0.062 * longest  # handle + text at 8 pt, inches
    return max(1, min(len(labels), int(width / per)))


def _adversary_handles(advs: list[str]) -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color=style.color_of("adversary", a), marker=style.marker_of("adversary", a), ms=4,
               lw=1.2, label=label_of(a))
        for a in advs
    ]  # fmt: skip


def _figure(width: float, height: float) -> Any:
    """An Agg figure at print size with the constrained layout (legends ``outside`` the axes)."""
    fig = agg_figure((width, height), style.DPI)
    fig.set_layout_engine("constrained", h_pad=0.03, w_pad=0.03, hspace=0.04, wspace=0.03)
    return fig


def _panel_grid(
    summary: list[dict[str, str]], ylabel: str, legend: list[str]
) -> tuple[Any, dict[tuple[str, str], Any], list[str], list[str], list[str]]:
    """A figure with a panel per (scenario, controller) of ``summary`` laid out by :func:`panel_layout`, shared
    axes, titles and labels set: ``fig, {(scenario, controller): ax}, scenarios, controllers, adversaries``."""
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    rows, cols, pos, mode = panel_layout(scen, ctrl)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH
    panel_h = min(2.3, max(1.3, 0.75 * width / cols))
    legend_rows = math.ceil(len(legend) / _legend_columns(legend, width))
    height = rows * panel_h + 0.45 + 0.16 * legend_rows + 0.25
    fig = _figure(width, height)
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
            ax.set_xlabel(RATIO_LABEL)
        if mode == "scenario rows":
            if i == 0:
                ax.set_title(label_of(c))
            if j == 0:
                ax.set_ylabel(f"{s}\n{ylabel}")
        elif mode == "controller rows":
            if i == 0:
                ax.set_title(s)
            if j == 0:
                ax.set_ylabel(f"{label_of(c)}\n{ylabel}")
        else:
            ax.set_title(label_of(c) if len(scen) == 1 else f"{s}: {label_of(c)}")
            if j == 0:
                ax.set_ylabel(ylabel)
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.25, lw=0.5)
    return fig, out, scen, ctrl, advs


def _ratio_axis(ax: Any, ratios: list[float]) -> None:
    ax.set_xscale("log")
    ax.set_xlim(ratios[0] / 1.12, ratios[-1] * 1.12)  # a little room at both ends
    _log_ticks(ax.xaxis, _ratio_ticks(ratios))


def _log_ticks(axis: Any, values: list[float], rotate: bool = False, digits: int = 3) -> None:
    """Ticks of a log ``axis`` (``ax.xaxis`` / ``ax.yaxis``) at ``values``, labelled plainly (``0.25``, ``8``)."""
    from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter, NullLocator

    axis.set_major_locator(FixedLocator(values))
    axis.set_major_formatter(FixedFormatter([f"{v:.{digits}g}" for v in values]))
    if rotate:
        for t in axis.get_ticklabels():
            t.set_rotation(60)
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


NICE_RATIOS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
"""Tick values of the speed-ratio axes (powers of 2) where at least 3 fall in the sweep's range."""


def _nice_ratios(lo: float, hi: float) -> list[float]:
    """The :data:`NICE_RATIOS` in ``[lo, hi]`` (with a little tolerance)."""
    return [v for v in NICE_RATIOS if lo * 0.999 <= v <= hi * 1.001]


def _ratio_ticks(ratios: list[float]) -> list[float]:
    """The powers of 2 in the sweep's range if there are >= 3, else at most 5 of its ratios, evenly picked,
    the ends included."""
    nice = _nice_ratios(ratios[0], ratios[-1])
    if len(nice) >= 3:
        return nice
    step = max(1, -(-(len(ratios) - 1) // 4))
    picked = ratios[::step]
    return picked if picked[-1] == ratios[-1] else [*picked, ratios[-1]]


def _title(fig: Any, text: str, scen: list[str] | None = None) -> None:
    """The figure's title (``: scenario`` appended for a single one), wrapped to the figure's width."""
    import textwrap

    size = float(style.RC["figure.titlesize"])
    full = text + (f": {scen[0]}" if scen and len(scen) == 1 else "")
    fig.suptitle(textwrap.fill(full, max(20, int(fig.get_figwidth() * 72 / (0.52 * size)))), fontsize=size)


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
    from matplotlib.lines import Line2D

    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    handles = _adversary_handles(advs)
    if thresholds is not None:
        handles.append(Line2D([], [], color="0.2", marker="|", ms=7, mew=1.5, lw=0.9,
                              label="threshold, 95% CI"))  # fmt: skip
    labels = [str(h.get_label()) for h in handles]
    with style.context():
        fig, axes, scen, _ctrl, advs = _panel_grid(summary, ylabel, labels)
        ratios = sorted({_num(r["speed_ratio"]) for r in summary})
        lo_x, hi_x = ratios[0] / 1.12, ratios[-1] * 1.12
        thr = {(t["controller"], t["adversary"], t["scenario"]): t for t in (thresholds or [])}
        cells: dict[tuple[str, str, str], list[dict[str, str]]] = {}
        for r in summary:
            cells.setdefault((r["scenario"], r["controller"], r["adversary"]), []).append(r)
        for (s, c), ax in axes.items():
            for a in advs:
                rows = sorted(cells.get((s, c, a), []), key=lambda r: _num(r["speed_ratio"]))
                if not rows:
                    continue
                x = np.array([_num(r["speed_ratio"]) for r in rows])
                y = np.array([_num(r[f"{metric}_rate"]) for r in rows])
                lo = np.array([_num(r.get(f"{metric}_lo")) for r in rows])
                hi = np.array([_num(r.get(f"{metric}_hi")) for r in rows])
                col = style.color_of("adversary", a)  # the same colour for an adversary in every figure
                ax.plot(x, y, color=col, marker=style.marker_of("adversary", a), ms=2.8, lw=1.0, label=a,
                        zorder=3)  # fmt: skip
                if np.isfinite(lo).any():
                    if len(advs) <= BAND_MAX:
                        ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0, zorder=1)
                    else:
                        ax.vlines(x, lo, hi, color=col, lw=0.6, alpha=0.55, zorder=2)
                t = thr.get((c, a, s))
                if t is not None and t["status"] == "crossed" and math.isfinite(_num(t["threshold"])):
                    tv = _num(t["threshold"])
                    cl, ch = _num(t.get("ci_low")), _num(t.get("ci_high"))
                    cl = min(max(cl if math.isfinite(cl) and cl > 0 else tv, lo_x), tv)
                    ch = max(min(ch if math.isfinite(ch) else tv, hi_x), tv)
                    if lo_x <= tv <= hi_x:
                        ax.errorbar([tv], [0.5], xerr=[[tv - cl], [ch - tv]], color=col, marker="|", ms=7,
                                    mew=1.5, elinewidth=0.9, capsize=0, zorder=4)  # fmt: skip
            if metric == "capture":
                ax.axhline(0.5, color="0.6", lw=0.6, ls=":", zorder=0)
            _ratio_axis(ax, ratios)
        leg_cols = _legend_columns(labels, fig.get_figwidth())
        fig.legend(handles=handles, loc="outside lower center", ncols=leg_cols, title="adversary")
        bands = "bands" if len(advs) <= BAND_MAX else "bars"
        _title(fig, f"{ylabel} vs speed ratio ({bands}: Wilson 95% intervals)", scen)
        return style.save(fig, path)


def failure_plot(summary: list[dict[str, str]], path: Path) -> list[Path]:
    """Draw the failures by outcome vs speed ratio into ``path`` (PNG, and a PDF beside it): per (scenario,
    controller) panel, the collision and timeout rates over every adversary's episodes, stacked (see the module
    docstring); returns the paths."""
    from matplotlib.patches import Patch

    with style.context():
        fig, axes, scen, _ctrl, advs = _panel_grid(
            summary, "fraction of episodes", ["collision", "timeout (blocked)"]
        )
        ratios = sorted({_num(r["speed_ratio"]) for r in summary})
        for (s, c), ax in axes.items():
            pooled: dict[float, list[float]] = {}
            for r in summary:
                if (r["scenario"], r["controller"]) != (s, c):
                    continue
                n = _num(r.get("episodes"))
                coll, tmo = _num(r["collision_rate"]), _num(r["timeout_rate"])
                w = n if math.isfinite(n) and n > 0 else 1.0
                acc = pooled.setdefault(_num(r["speed_ratio"]), [0.0, 0.0, 0.0])
                acc[0] += w * coll
                acc[1] += w * tmo
                acc[2] += w
            x = np.array(sorted(pooled))
            coll_r = np.array([pooled[v][0] / pooled[v][2] for v in x])
            tmo_r = np.array([pooled[v][1] / pooled[v][2] for v in x])
            ax.fill_between(x, 0, coll_r, color=style.OUTCOME_COLORS["collision"], lw=0, alpha=0.85)
            ax.fill_between(x, coll_r, coll_r + tmo_r, color=style.OUTCOME_COLORS["timeout"], lw=0)
            ax.plot(x, coll_r + tmo_r, color="0.35", lw=0.8)
            _ratio_axis(ax, ratios)
        handles = [
            Patch(color=style.OUTCOME_COLORS["collision"], alpha=0.85, label="collision"),
            Patch(color=style.OUTCOME_COLORS["timeout"], label="timeout (blocked)"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=2)
        _title(fig, f"failures by outcome, pooled over {len(advs)} adversaries", scen)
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
    have = sorted({_num(r["speed_ratio"]) for r in summary})
    near = list(dict.fromkeys(min(have, key=lambda x: abs(math.log(x / q))) for q in ratios))
    panels = [(s, q) for s in scen for q in near]
    cols = min(len(panels), 2 if len(advs) <= 10 else 1)
    rows = math.ceil(len(panels) / cols)
    ticks_h = 0.075 * max(len(label_of(a)) for a in advs) * 0.75 + 0.2  # rotated labels, inches
    panel_h = 0.22 * len(ctrl) + 0.35
    height = rows * panel_h + ticks_h + 0.35
    with style.context():
        fig = _figure(style.FULL_WIDTH, height)
        axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
        im = None
        for idx, (s, q) in enumerate(panels):
            i, j = divmod(idx, cols)
            ax = axes[i][j]
            grid = np.full((len(ctrl), len(advs)), np.nan)
            for r in summary:
                if r["scenario"] == s and _num(r["speed_ratio"]) == q:
                    grid[ctrl.index(r["controller"]), advs.index(r["adversary"])] = 100 * _num(
                        r["capture_rate"]
                    )
            im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto")
            for a in range(len(ctrl)):
                for b in range(len(advs)):
                    if np.isfinite(grid[a, b]):
                        ax.text(b, a, f"{grid[a, b]:.0f}", ha="center", va="center", fontsize=style.MIN_FONT_PT,
                                color="white" if grid[a, b] < 50 else "black")  # fmt: skip
            ax.set_xticks(range(len(advs)), [label_of(a) for a in advs], rotation=50, ha="right",
                          rotation_mode="anchor")  # fmt: skip
            ax.set_yticks(range(len(ctrl)), [label_of(c) for c in ctrl])
            ax.tick_params(length=0)
            ax.set_title(f"{s}, speed ratio {q:.3g}")
        for idx in range(len(panels), rows * cols):
            axes[idx // cols][idx % cols].set_visible(False)
        if im is not None:
            fig.colorbar(im, ax=axes, shrink=0.9, aspect=25, pad=0.01, label="capture rate [%]")
        return style.save(fig, path)


def _edge_marker(
    ax: Any, x: float, y: float, color: str, right: bool, *, vertical: bool = False, size: float = 5.0
) -> None:
    """A not-reached threshold at the edge of the probed range: a triangle pointing out of it."""
    marker = (">" if right else "<") if not vertical else ("^" if right else "v")
    ax.plot([x], [y], marker=marker, color=color, ms=size, ls="none", zorder=4)


def _annotate(
    ax: Any, x: float, y: float, text: str, color: str, xlim: tuple[float, float], dy: float
) -> None:
    """``text`` just above ``(x, y)`` on a log-x axes, aligned so that it stays inside ``xlim``."""
    u = (math.log(x) - math.log(xlim[0])) / (math.log(xlim[1]) - math.log(xlim[0]))
    ha = "left" if u < 0.3 else "right" if u > 0.7 else "center"
    ax.annotate(text, (x, y), xytext=(0, dy), textcoords="offset points", ha=ha, va="bottom", color=color,
                fontsize=style.MIN_FONT_PT)  # fmt: skip


def robust_plot(robust: list[dict[str, str]], ratio_range: tuple[float, float], path: Path) -> list[Path]:
    """The robust threshold of every robot (``robust.csv``'s rows): a panel per scenario (at most 4 columns), a
    row per controller in its colour, the threshold with its 95 % interval on a log speed-ratio axis, the
    attaining adversary named above it in the adversary's colour; a threshold beyond the probed range
    ``ratio_range`` (``never captures`` / ``always captures``) is a triangle at its edge. Writes the PNG
    ``path`` and a PDF beside it; returns both, or ``[]`` without rows."""
    if not robust:
        return []
    from matplotlib.lines import Line2D

    scen = list(dict.fromkeys(r["scenario"] for r in robust))
    ctrl = list(dict.fromkeys(r["controller"] for r in robust))
    cols = _flat_columns(len(scen))
    rows = math.ceil(len(scen) / cols)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH + 0.8
    panel_h = 0.42 * len(ctrl) + 0.45
    rmin, rmax = ratio_range
    xlim = (rmin / 1.6, rmax * 1.6)
    with style.context():
        fig = _figure(width, rows * panel_h + 0.9)
        axes = fig.subplots(rows, cols, squeeze=False, sharex=True, sharey=True)
        for idx in range(len(scen), rows * cols):
            axes[idx // cols][idx % cols].set_visible(False)
        for idx, s in enumerate(scen):
            i, j = divmod(idx, cols)
            ax = axes[i][j]
            ax.axvspan(xlim[0], rmin, color="0.92", lw=0, zorder=0)
            ax.axvspan(rmax, xlim[1], color="0.92", lw=0, zorder=0)
            for y, c in enumerate(ctrl):
                r = next((r for r in robust if (r["scenario"], r["controller"]) == (s, c)), None)
                if r is None:
                    continue
                cc = style.color_of("controller", c)
                adv = r.get("adversary", "")
                acol = style.color_of("adversary", adv) if adv else "0.3"
                st, thr = r["status"], _num(r["threshold"])
                if st == "crossed" and math.isfinite(thr):
                    lo, hi = _num(r["ci_low"]), _num(r["ci_high"])
                    lo = min(max(lo if math.isfinite(lo) and lo > 0 else thr, xlim[0]), thr)
                    hi = max(min(hi if math.isfinite(hi) else thr, xlim[1]), thr)
                    ax.errorbar([thr], [y], xerr=[[thr - lo], [hi - thr]], fmt="o", color=cc, ms=4.5, capsize=2.5,
                                elinewidth=1.2, zorder=4)  # fmt: skip
                    _annotate(ax, thr, y, f"{thr:.2f} {label_of(adv)}", acol, xlim, 3)
                else:
                    right = st == "never captures"
                    x = rmax if right else rmin
                    _edge_marker(ax, x * (1.12 if right else 1 / 1.12), y, cc, right, size=6)
                    _annotate(ax, x, y, f"{'>' if right else '<'} {x:.3g} {label_of(adv)}", acol, xlim, 3)
            ax.set_xscale("log")
            ax.set_xlim(*xlim)
            _log_ticks(ax.xaxis, _nice_ratios(rmin, rmax) or [rmin, rmax])
            ax.set_ylim(len(ctrl) - 0.35, -0.75)
            ax.set_yticks(range(len(ctrl)), [label_of(c) for c in ctrl])
            ax.tick_params(axis="y", length=0)
            ax.grid(axis="x", alpha=0.25, lw=0.5)
            ax.set_title(s)
            if i == rows - 1 or idx + cols >= len(scen):
                ax.xaxis.set_tick_params(labelbottom=True)
                ax.set_xlabel(RATIO_LABEL)
        handles = [
            Line2D([], [], color="0.3", marker="o", ms=4, lw=1.2, label="threshold, 95% CI"),
            Line2D([], [], color="0.3", marker=">", ms=5, ls="none", label="beyond the probed range (grey)"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=2)
        _title(fig, "robust threshold: the worst adversary's (named above)")
        return style.save(fig, path)


def _k_of(spec: str) -> tuple[tuple[str, ...], float] | None:
    """``(the spec without k, k)`` of a navfn controller spec, None for any other controller."""
    try:
        name, args, opts = registry.parse_spec(spec)
    except Exception:  # noqa: BLE001 - not a spec this plot can read
        return None
    if name != "navfn":
        return None
    k = float(opts.pop("k", 10.0))
    return (name, *map(str, args), *(f"{a}={b}" for a, b in sorted(opts.items()))), k


def k_sweeps(robust: list[dict[str, str]]) -> dict[str, list[tuple[float, dict[str, str]]]]:
    """Per scenario, the robust rows of the largest family of >= 3 navfn controllers differing only in k,
    sorted by k (scenarios without one are left out)."""
    out: dict[str, list[tuple[float, dict[str, str]]]] = {}
    for scen in dict.fromkeys(r["scenario"] for r in robust):
        fams: dict[tuple[str, ...], list[tuple[float, dict[str, str]]]] = {}
        for r in robust:
            got = _k_of(r["controller"]) if r["scenario"] == scen else None
            if got is not None:
                fams.setdefault(got[0], []).append((got[1], r))
        best = max(fams.values(), key=len, default=[])
        if len({k for k, _ in best}) >= 3:
            out[scen] = sorted(best, key=lambda kr: kr[0])
    return out


def k_sweep_plot(
    summary: list[dict[str, str]], robust: list[dict[str, str]], ratio_range: tuple[float, float], path: Path
) -> list[Path]:
    """Draw the robust threshold and the collision rate against k (:func:`k_sweeps`) into ``path`` (PNG) and
    its ``.pdf`` sibling; returns both paths, or ``[]`` when no scenario has a k sweep.

    A column per scenario (at most 4; more wrap into further pairs of rows): above, the robust threshold at
    each k in the k's colour (:func:`navgame.viz.style.navfn_color`) with its 95 % interval and the attaining
    adversary's name in its colour (triangles: not reached in the probed range); below, the collision rate of
    every episode (black squares) and per adversary."""
    sweeps = k_sweeps(robust)
    if not sweeps:
        return []
    from matplotlib.lines import Line2D

    rmin, rmax = ratio_range
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    names = list(sweeps)
    cols = min(len(names), style.MAX_COLUMNS)
    blocks = math.ceil(len(names) / cols)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH + 0.6
    handles = [*_adversary_handles(advs),
               Line2D([], [], color="k", marker="s", ms=4, lw=1.8, label="every episode")]  # fmt: skip
    leg_cols = _legend_columns([str(h.get_label()) for h in handles], width)
    height = blocks * 4.0 + 0.45 + 0.16 * math.ceil(len(handles) / leg_cols) + 0.25
    with style.context():
        fig = _figure(width, height)
        axes = fig.subplots(2 * blocks, cols, squeeze=False, sharex="col")
        for idx in range(len(names), blocks * cols):
            axes[2 * (idx // cols)][idx % cols].set_visible(False)
            axes[2 * (idx // cols) + 1][idx % cols].set_visible(False)
        for idx, scen in enumerate(names):
            rows = sweeps[scen]
            b, j = divmod(idx, cols)
            top, bottom = axes[2 * b][j], axes[2 * b + 1][j]
            ks = [k for k, _ in rows]
            pad = 2.5 if len(ks) <= 5 else 1.6  # room for the names at both ends
            xlim = (min(ks) / pad, max(ks) * pad)
            top.axhspan(rmin / 1.9, rmin, color="0.92", lw=0, zorder=0)
            top.axhspan(rmax, rmax * 1.9, color="0.92", lw=0, zorder=0)
            for k, r in rows:
                st, thr = r["status"], _num(r["threshold"])
                lo, hi = _num(r["ci_low"]), _num(r["ci_high"])
                kc = style.navfn_color(k)
                adv = r.get("adversary", "")
                acol = style.color_of("adversary", adv) if adv else "0.3"
                if st == "crossed" and math.isfinite(thr):
                    lo = min(max(lo if math.isfinite(lo) and lo > 0 else thr, rmin / 1.8), thr)
                    hi = max(min(hi if math.isfinite(hi) else thr, rmax * 1.8), thr)
                    top.errorbar([k], [thr], yerr=[[thr - lo], [hi - thr]], fmt="o", color=kc, ms=4.5, capsize=2.5,
                                 mec="k", mew=0.4, zorder=4)  # fmt: skip
                    y, y_low = hi, lo
                else:
                    right = st == "never captures"
                    y = y_low = rmax * 1.15 if right else rmin / 1.15
                    _edge_marker(top, k, y, kc, right, vertical=True, size=6)
                if adv and len(ks) <= 5:
                    top.annotate(label_of(adv), (k, y), xytext=(0, 3), textcoords="offset points", ha="center",
                                 va="bottom", color=acol, fontsize=style.MIN_FONT_PT)  # fmt: skip
                elif adv:  # many ks: the names upright, below the interval
                    top.annotate(
                        label_of(adv),
                        (k, y_low),
                        xytext=(0, -4),
                        textcoords="offset points",
                        ha="center",
                        va="top",
                        color=acol,
                        fontsize=style.MIN_FONT_PT,
                        rotation=90,
                    )
            top.set_yscale("log")
            top.set_xscale("log")
            top.set_xlim(*xlim)
            top.set_ylim(rmin / 1.9, rmax * 1.9)
            _log_ticks(top.yaxis, _nice_ratios(rmin, rmax) or [rmin, rmax])
            top.set_title(scen)
            top.grid(alpha=0.25, lw=0.5)
            ctrls = {r["controller"]: k for k, r in rows}
            tot_c: dict[float, list[float]] = {}
            for a in advs:
                xs, ys = [], []
                for c, k in ctrls.items():
                    cells = [
                        x for x in summary if (x["scenario"], x["controller"], x["adversary"]) == (scen, c, a)
                    ]
                    n = sum(_num(x["episodes"]) for x in cells)
                    coll = sum(_num(x["collisions"]) for x in cells)
                    tot_c.setdefault(k, [0.0, 0.0])
                    tot_c[k][0] += coll
                    tot_c[k][1] += n
                    if n:
                        xs.append(k)
                        ys.append(coll / n)
                if xs:
                    order = np.argsort(xs)
                    bottom.plot(np.array(xs)[order], np.array(ys)[order], color=style.color_of("adversary", a),
                                marker=style.marker_of("adversary", a), lw=0.9, ms=2.8, alpha=0.85)  # fmt: skip
            allk = sorted(k for k in tot_c if tot_c[k][1] > 0)
            bottom.plot(
                allk, [tot_c[k][0] / tot_c[k][1] for k in allk], "s-", color="k", lw=1.8, ms=4, zorder=5
            )
            bottom.set_xscale("log")
            bottom.set_xlim(*xlim)
            bottom.set_ylim(-0.03, 1.03)
            bottom.set_xlabel("navigation function k")
            bottom.grid(alpha=0.25, lw=0.5)
            _log_ticks(bottom.xaxis, ks, rotate=len(ks) > 4, digits=6)
            if j == 0:
                top.set_ylabel("robust threshold\n(speed ratio, 95% CI)")
                bottom.set_ylabel("collision rate\n(all ratios)")
        fig.legend(handles=handles, loc="outside lower center", ncols=leg_cols, title="adversary")
        _title(fig, "robust threshold and collision rate against k")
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
    ratios = [_num(r["speed_ratio"]) for r in summary]
    rng = (min(ratios), max(ratios))
    figures: list[tuple[str, Callable[[], list[Path]]]] = [
        ("capture_vs_ratio", lambda: grid_plot(summary, thresholds, "capture", "capture rate",
                                               out / "capture_vs_ratio.png")),
        ("collision_vs_ratio", lambda: grid_plot(summary, None, "collision", "collision rate",
                                                 out / "collision_vs_ratio.png")),
        ("failure_shares", lambda: failure_plot(summary, out / "failure_shares.png")),
        ("crossplay", lambda: crossplay_plot(summary, out / "crossplay.png")),
        ("robust_threshold", lambda: robust_plot(robust or [], rng, out / "robust_threshold.png")),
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
