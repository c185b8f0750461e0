"""Pieces the benchmark's figures share (:mod:`navgame.viz.bench_plots`, :mod:`navgame.viz.robust_plots`): the
panel layout, print-size figures, log-ratio axes and ticks, legends and titles, table fields as numbers."""

from __future__ import annotations

import math
import textwrap
from typing import Any

from matplotlib.lines import Line2D
from matplotlib.ticker import FixedFormatter, FixedLocator, NullFormatter, NullLocator

from navgame.viz import style
from navgame.viz.world import agg_figure

__all__ = [
    "RATIO_LABEL",
    "NICE_RATIOS",
    "num",
    "flat_columns",
    "panel_layout",
    "legend_columns",
    "adversary_handles",
    "figure",
    "ratio_axis",
    "log_ticks",
    "nice_ratios",
    "ratio_ticks",
    "title",
]


RATIO_LABEL = r"speed ratio $v_\mathrm{robot}\,/\,v_\mathrm{obstacle}$"
"""The x label of every plot against the speed ratio (dimensionless)."""


def num(text: str | None) -> float:
    """A table field as a float (NaN if it is not a number)."""
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def flat_columns(n: int) -> int:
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
        mode, cols = "wrapped", flat_columns(len(cells))
        pos = {cell: divmod(k, cols) for k, cell in enumerate(cells)}
    rows = 1 + max((r for r, _ in pos.values()), default=0)
    return rows, cols, pos, mode


def legend_columns(labels: list[str], width: float) -> int:
    """Legend columns that fit ``width`` inches at 8 pt for the longest of ``labels``."""
    longest = max((len(s) for s in labels), default=8)
    per = 0.45 + 0.062 * longest  # handle + text at 8 pt, inches
    return max(1, min(len(labels), int(width / per)))


def adversary_handles(advs: list[str]) -> list[Any]:
    """Legend handles of the adversaries ``advs`` of a figure: each in its pair of
    :func:`navgame.viz.style.identities`, labelled by :func:`navgame.viz.style.labels_of`."""
    ids, names = style.identities("adversary", advs), style.labels_of(advs)
    return [Line2D([], [], color=ids[a][0], marker=ids[a][1], ms=4, lw=1.2, label=names[a]) for a in advs]


def figure(width: float, height: float) -> Any:
    """An Agg figure at print size with the constrained layout (legends ``outside`` the axes)."""
    fig = agg_figure((width, height), style.DPI)
    fig.set_layout_engine("constrained", h_pad=0.03, w_pad=0.03, hspace=0.04, wspace=0.03)
    return fig


def ratio_axis(ax: Any, ratios: list[float]) -> None:
    ax.set_xscale("log")
    ax.set_xlim(ratios[0] / 1.12, ratios[-1] * 1.12)  # a little room at both ends
    log_ticks(ax.xaxis, ratio_ticks(ratios))


def log_ticks(axis: Any, values: list[float], rotate: bool = False, digits: int = 3) -> None:
    """Ticks of a log ``axis`` (``ax.xaxis`` / ``ax.yaxis``) at ``values``, labelled plainly (``0.25``, ``8``)."""
    axis.set_major_locator(FixedLocator(values))
    axis.set_major_formatter(FixedFormatter([f"{v:.{digits}g}" for v in values]))
    if rotate:
        for t in axis.get_ticklabels():
            t.set_rotation(60)
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


NICE_RATIOS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
"""Tick values of the speed-ratio axes (powers of 2) where at least 3 fall in the sweep's range."""


def nice_ratios(lo: float, hi: float) -> list[float]:
    """The :data:`NICE_RATIOS` in ``[lo, hi]`` (with a little tolerance)."""
    return [v for v in NICE_RATIOS if lo * 0.999 <= v <= hi * 1.001]


def ratio_ticks(ratios: list[float]) -> list[float]:
    """The powers of 2 in the sweep's range if there are >= 3, else at most 5 of its ratios, evenly picked,
    the ends included."""
    nice = nice_ratios(ratios[0], ratios[-1])
    if len(nice) >= 3:
        return nice
    step = max(1, -(-(len(ratios) - 1) // 4))
    picked = ratios[::step]
    return picked if picked[-1] == ratios[-1] else [*picked, ratios[-1]]


def title(fig: Any, text: str, scen: list[str] | None = None) -> None:
    """The figure's title (``: scenario`` appended for a single one), wrapped to the figure's width."""
    size = float(style.RC["figure.titlesize"])
    full = text + (f": {scen[0]}" if scen and len(scen) == 1 else "")
    fig.suptitle(textwrap.fill(full, max(20, int(fig.get_figwidth() * 72 / (0.52 * size)))), fontsize=size)
