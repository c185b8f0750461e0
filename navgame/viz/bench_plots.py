"""The benchmark's plots, drawn from the rows of its tables (``summary.csv``, ``thresholds.csv``).

==========================  ===================================================================================
file                        what it shows
==========================  ===================================================================================
``capture_vs_ratio.png``    capture rate vs speed ratio, a panel per (scenario row, controller column), one line
                            per adversary with its Wilson 95 % band; each crossed threshold as a dashed
                            vertical line in the adversary's colour with its bootstrap interval shaded
``collision_vs_ratio.png``  the collision rate likewise (no threshold markers)
``failure_shares.png``      the failures by outcome, stacked: collision rate (red) and collision + timeout rate
                            (blue: every failure; the gap between them is the timeouts) vs speed ratio, a panel
                            per (scenario, controller), one line style per adversary
``threshold_vs_k.png/.pdf`` drawn when a sweep has >= 3 navfn controllers differing only in k (per scenario):
                            a column per scenario, the robust threshold vs k (log x) with its interval (arrows:
                            not reached, at the edge of the range) above, the collision rate vs k (every
                            episode, and per adversary) below
==========================  ===================================================================================

Rows are plain ``dict[str, str]`` as :class:`csv.DictReader` reads them (``navgame plot DIR`` reads them with
:func:`navgame.bench.files.read_tables`; the robust rows are ``robust.csv``'s). matplotlib is imported when a
plot is drawn.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from navgame import registry
from navgame.viz.style import color_of

__all__ = ["grid_plot", "failure_plot", "k_sweeps", "k_sweep_plot", "draw_bench_plots"]

LINESTYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 3)), (0, (8, 2)), (0, (3, 1, 1, 1, 1, 1))]
"""One line style per adversary in :func:`failure_plot` (cycled)."""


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
    plt = _pyplot()
    fig, axes, scen, ctrl, advs = _panels(plt, summary)
    ratios = sorted({_num(r["speed_ratio"]) for r in summary})
    lo_x, hi_x = ratios[0] / 1.12, ratios[-1] * 1.12  # log axis, a little room at both ends
    thr = {(t["controller"], t["adversary"], t["scenario"]): t for t in (thresholds or [])}
    for i, s in enumerate(scen):
        for j, c in enumerate(ctrl):
            ax = axes[i][j]
            for a in advs:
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
                col = color_of("adversary", a)  # the same colour for an adversary in every figure
                ax.plot(x, y, "o-", color=col, ms=3, lw=1.4, label=a)
                ax.fill_between(x, lo, hi, color=col, alpha=0.15, lw=0)
                t = thr.get((c, a, s))
                if t is not None and t["status"] == "crossed" and math.isfinite(_num(t["threshold"])):
                    tv = _num(t["threshold"])
                    if lo_x <= tv <= hi_x:
                        ax.axvline(tv, color=col, ls="--", lw=1.0)
                    cl, ch = _num(t["ci_low"]), _num(t["ci_high"])
                    if math.isfinite(cl) or math.isfinite(ch):
                        cl = max(cl if math.isfinite(cl) and cl > 0 else lo_x, lo_x)
                        ch = min(ch if math.isfinite(ch) else hi_x, hi_x)
                        if ch > cl:
                            ax.axvspan(cl, ch, color=col, alpha=0.10, lw=0)
            if metric == "capture":
                ax.axhline(0.5, color="0.6", lw=0.7, ls=":")
            ax.set_xscale("log")
            ax.set_xlim(lo_x, hi_x)
            _log_ticks(ax.xaxis, _ratio_ticks(ratios))
            _dress(ax, i, j, len(scen), s, c, ylabel)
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
    _save(fig, path)


def _panels(plt: Any, summary: list[dict[str, str]]) -> tuple[Any, Any, list[str], list[str], list[str]]:
    """A figure with a panel per (scenario row, controller column) of ``summary``: ``fig, axes, scenarios,
    controllers, adversaries`` (each in table order)."""
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    fig, axes = plt.subplots(
        len(scen), len(ctrl), figsize=(3.3 * len(ctrl) + 1.8, 2.7 * len(scen) + 0.6), squeeze=False,
        sharex=True, sharey=True,
    )  # fmt: skip
    return fig, axes, scen, ctrl, advs


def _log_ticks(axis: Any, values: list[float], rotate: bool = False, digits: int = 3) -> None:
    """Ticks of a log ``axis`` (``ax.xaxis`` / ``ax.yaxis``) at ``values``, labelled plainly (``0.25``, ``8``)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    axis.set_major_locator(FixedLocator(values))
    axis.set_ticklabels([f"{v:.{digits}g}" for v in values], rotation=60 if rotate else 0)
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def _ratio_ticks(ratios: list[float]) -> list[float]:
    """At most 7 of the sweep's ratios, evenly picked, the ends included."""
    step = max(1, -(-(len(ratios) - 1) // 6))
    picked = ratios[::step]
    return picked if picked[-1] == ratios[-1] else [*picked, ratios[-1]]


def _dress(ax: Any, i: int, j: int, rows: int, scenario: str, controller: str, ylabel: str) -> None:
    """Limits, grid, titles and labels of panel ``(i, j)`` of a :func:`_panels` figure with ``rows`` rows."""
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.25)
    if i == 0:
        ax.set_title(controller, fontsize=9)
    if j == 0:
        ax.set_ylabel(f"{scenario}\n{ylabel}", fontsize=9)
    if i == rows - 1:
        ax.set_xlabel("speed ratio v_robot / v_obstacle", fontsize=9)
    ax.tick_params(labelsize=8)


def _save(fig: Any, path: Path) -> None:
    """Save ``fig`` to ``path`` through a temporary file and a rename, and close it."""
    import matplotlib.pyplot as plt

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def failure_plot(summary: list[dict[str, str]], path: Path) -> None:
    """Draw the failures by outcome vs speed ratio into ``path`` (see the module docstring)."""
    plt = _pyplot()
    fig, axes, scen, ctrl, advs = _panels(plt, summary)
    for i, s in enumerate(scen):
        for j, c in enumerate(ctrl):
            ax = axes[i][j]
            for k, a in enumerate(advs):
                rows = [r for r in summary if (r["scenario"], r["controller"], r["adversary"]) == (s, c, a)]
                rows.sort(key=lambda r: _num(r["speed_ratio"]))
                if not rows:
                    continue
                x = [_num(r["speed_ratio"]) for r in rows]
                col = [_num(r["collision_rate"]) for r in rows]
                tot = [cc + _num(r["timeout_rate"]) for cc, r in zip(col, rows)]
                ls = LINESTYLES[k % len(LINESTYLES)]
                ax.plot(x, tot, color="tab:blue", ls=ls, lw=1.3, label=a)
                ax.plot(x, col, color="tab:red", ls=ls, lw=1.3, zorder=3)
                if len(advs) == 1:
                    ax.fill_between(x, 0, col, color="tab:red", alpha=0.2, lw=0)
                    ax.fill_between(x, col, tot, color="tab:blue", alpha=0.2, lw=0)
            ax.set_xscale("log")
            _log_ticks(ax.xaxis, _ratio_ticks(sorted({_num(r["speed_ratio"]) for r in summary})))
            _dress(ax, i, j, len(scen), s, c, "fraction of episodes")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8, title="adversary (style)", title_fontsize=8,
               frameon=False)  # fmt: skip
    fig.suptitle(
        "failures by outcome: red = collision rate, blue = collision + timeout (every failure)", fontsize=10
    )
    fig.tight_layout(rect=(0, 0, 1 - 1.8 / fig.get_figwidth(), 0.97))
    _save(fig, path)


def crossplay_plot(summary: list[dict[str, str]], path: Path, ratios: tuple[float, ...] = (2.0, 4.0)) -> None:
    """Heat maps of the robot's capture rate (controllers x adversaries) at the suite's ratios nearest
    ``ratios``, a panel per (scenario, ratio), each cell annotated with its rate: which adversary breaks which
    robot at a glance (dark = the adversary blocks)."""
    plt = _pyplot()
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    ctrl = list(dict.fromkeys(r["controller"] for r in summary))
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    have = sorted({_num(r["speed_ratio"]) for r in summary})
    near = [min(have, key=lambda x: abs(math.log(x / q))) for q in ratios]
    panels = [(s, q) for s in scen for q in near]
    cols = min(len(panels), 2)
    rows = math.ceil(len(panels) / cols)
    width = 0.55 * len(advs) * cols + 3.0
    fig, axes = plt.subplots(rows, cols, figsize=(width, (0.45 * len(ctrl) + 1.8) * rows), squeeze=False,
                             layout="constrained")  # fmt: skip
    for idx, (s, q) in enumerate(panels):
        ax = axes[idx // cols][idx % cols]
        grid = np.full((len(ctrl), len(advs)), np.nan)
        for r in summary:
            if r["scenario"] == s and _num(r["speed_ratio"]) == q:
                grid[ctrl.index(r["controller"]), advs.index(r["adversary"])] = _num(r["capture_rate"])
        im = ax.imshow(grid, vmin=0, vmax=1, cmap="viridis", aspect="auto")
        for i in range(len(ctrl)):
            for j in range(len(advs)):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", fontsize=8,
                            color="white" if grid[i, j] < 0.5 else "black")  # fmt: skip
        ax.set_xticks(range(len(advs)), [_short(a) for a in advs], rotation=60, ha="right", fontsize=8)
        ax.set_yticks(range(len(ctrl)), [_short(c) for c in ctrl] if idx % cols == 0 else [], fontsize=8)
        ax.set_title(f"{s}, speed ratio {q:g}", fontsize=9)
    for idx in range(len(panels), rows * cols):
        axes[idx // cols][idx % cols].axis("off")
    fig.colorbar(im, ax=axes, shrink=0.8, label="capture rate")
    _save(fig, path)


def _short(spec: str) -> str:
    """A spec shortened for a tick label (model paths to their file name)."""
    return spec.rsplit("/", 1)[-1].removesuffix(".zip") if "/" in spec else spec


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
    its ``.pdf`` sibling; returns both paths, or ``[]`` when no scenario has a k sweep."""
    sweeps = k_sweeps(robust)
    if not sweeps:
        return []
    plt = _pyplot()
    rmin, rmax = ratio_range
    fig, axes = plt.subplots(
        2, len(sweeps), figsize=(4.2 * len(sweeps) + 1.6, 6.0), squeeze=False, sharex="col"
    )
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    for j, (scen, rows) in enumerate(sweeps.items()):
        top, bottom = axes[0][j], axes[1][j]
        for k, r in rows:
            st, thr = r["status"], _num(r["threshold"])
            lo, hi = _num(r["ci_low"]), _num(r["ci_high"])
            if st == "crossed":
                lo = max(lo, rmin / 1.5)
                hi = min(hi, rmax * 1.5)
                top.errorbar([k], [thr], yerr=[[thr - lo], [hi - thr]], fmt="o", color="k", ms=4, capsize=3)
            else:
                y = rmax if st == "never captures" else rmin
                top.annotate("", xy=(k, y * (1.4 if y == rmax else 1 / 1.4)), xytext=(k, y),
                             arrowprops={"arrowstyle": "->", "color": "tab:red"})  # fmt: skip
                top.plot([k], [y], "v" if y == rmin else "^", color="tab:red", ms=5)
        ks = [k for k, _ in rows]
        top.axhline(rmin, color="0.7", lw=0.7, ls=":")
        top.axhline(rmax, color="0.7", lw=0.7, ls=":")
        top.set_yscale("log")
        top.set_xscale("log")
        top.set_ylim(rmin / 1.7, rmax * 1.7)
        _log_ticks(
            top.yaxis, [v for v in (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0) if rmin <= v <= rmax] or [rmin, rmax]
        )
        top.set_title(scen, fontsize=10)
        top.grid(alpha=0.25, which="both")
        ctrls = {r["controller"]: k for k, r in rows}
        tot_c: dict[float, list[float]] = {}
        for a in advs:
            xs, ys = [], []
            for ctrl, k in ctrls.items():
                cells = [
                    x for x in summary if (x["scenario"], x["controller"], x["adversary"]) == (scen, ctrl, a)
                ]
                n = sum(_num(x["episodes"]) for x in cells)
                c = sum(_num(x["collisions"]) for x in cells)
                tot_c.setdefault(k, [0.0, 0.0])
                tot_c[k][0] += c
                tot_c[k][1] += n
                if n:
                    xs.append(k)
                    ys.append(c / n)
            bottom.plot(xs, ys, "o-", color=color_of("adversary", a), lw=0.9, ms=2.5, alpha=0.7, label=a)
        allk = sorted(tot_c)
        bottom.plot(allk, [tot_c[k][0] / tot_c[k][1] for k in allk], "s-", color="k", lw=2, ms=4, label="all")
        bottom.set_xscale("log")
        bottom.set_ylim(-0.03, 1.03)
        bottom.set_xlabel("navigation function k", fontsize=9)
        bottom.grid(alpha=0.25, which="both")
        _log_ticks(bottom.xaxis, ks, rotate=True, digits=6)
        if j == 0:
            top.set_ylabel("robust threshold\n(speed ratio, 95% CI)", fontsize=9)
            bottom.set_ylabel("collision rate\n(all ratios)", fontsize=9)
    handles, labels = axes[1][0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="center right", fontsize=8, title="adversary", title_fontsize=8, frameon=False
    )
    fig.suptitle("robust capture-failure threshold and collision rate against k", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / fig.get_figwidth(), 0.96))
    pdf = path.with_suffix(".pdf")
    fig.savefig(pdf.with_name(f".{pdf.name}.{os.getpid()}.tmp.pdf"))
    os.replace(pdf.with_name(f".{pdf.name}.{os.getpid()}.tmp.pdf"), pdf)
    _save(fig, path)
    return [path, pdf]


def draw_bench_plots(
    out: Path,
    summary: list[dict[str, str]],
    thresholds: list[dict[str, str]],
    robust: list[dict[str, str]] | None = None,
) -> list[Path]:
    """Write ``capture_vs_ratio.png``, ``collision_vs_ratio.png``, ``failure_shares.png`` and, with the rows of
    ``robust.csv`` holding a k sweep, ``threshold_vs_k.png`` / ``.pdf`` into ``out``; returns their paths (a
    stale k-sweep figure is removed when the tables no longer hold a sweep)."""
    out = Path(out)
    cap = out / "capture_vs_ratio.png"
    col = out / "collision_vs_ratio.png"
    fail = out / "failure_shares.png"
    grid_plot(summary, thresholds, "capture", "capture rate", cap)
    grid_plot(summary, None, "collision", "collision rate", col)
    failure_plot(summary, fail)
    cross = out / "crossplay.png"
    crossplay_plot(summary, cross)
    paths = [cap, col, fail, cross]
    ratios = [_num(r["speed_ratio"]) for r in summary]
    kpaths = k_sweep_plot(summary, robust or [], (min(ratios), max(ratios)), out / "threshold_vs_k.png")
    if not kpaths:
        for name in ("threshold_vs_k.png", "threshold_vs_k.pdf"):
            (out / name).unlink(missing_ok=True)
    return paths + kpaths
