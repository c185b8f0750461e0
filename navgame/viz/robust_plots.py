"""The robust-threshold figures of a benchmark, from ``robust.csv``'s rows: ``robust_threshold`` (each robot's
robust threshold and its adversary, a panel per scenario) and ``threshold_vs_k`` (against the navigation
function's k, for a k sweep). Drawn by :func:`navgame.viz.bench_plots.draw_bench_plots`, in the style of
:mod:`navgame.viz.style`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.lines import Line2D

from navgame import registry
from navgame.sim import DEFAULT_K
from navgame.viz import panels, style

__all__ = ["robust_plot", "k_sweeps", "k_sweep_plot"]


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


def robust_plot(
    robust: list[dict[str, str]],
    ratio_range: tuple[float, float],
    path: Path,
    adversaries: list[str] | None = None,
) -> list[Path]:
    """The robust threshold of every robot (``robust.csv``'s rows): a panel per scenario (at most 4 columns), a
    row per controller in its colour, the threshold with its 95 % interval on a log speed-ratio axis, the
    attaining adversary named above it in the adversary's colour; a threshold beyond the probed range
    ``ratio_range`` (``never captures`` / ``always captures``) is a triangle at its edge. Writes the PNG
    ``path`` and a PDF beside it; returns both, or ``[]`` without rows. ``adversaries``: every adversary of
    the suite (default: the attaining ones), so that each has the colour it has in the other figures
    (:func:`navgame.viz.style.identities` of the same set)."""
    if not robust:
        return []
    scen = list(dict.fromkeys(r["scenario"] for r in robust))
    ctrl = list(dict.fromkeys(r["controller"] for r in robust))
    advs = [a for a in dict.fromkeys([*(adversaries or []), *(r.get("adversary", "") for r in robust)]) if a]
    adv_ids, adv_names = style.identities("adversary", advs), style.labels_of(advs)
    ctrl_ids, ctrl_names = style.identities("controller", ctrl), style.labels_of(ctrl)
    cols = panels.flat_columns(len(scen))
    rows = math.ceil(len(scen) / cols)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH + 0.8
    panel_h = 0.42 * len(ctrl) + 0.45
    rmin, rmax = ratio_range
    xlim = (rmin / 1.6, rmax * 1.6)
    with style.context():
        fig = panels.figure(width, rows * panel_h + 0.9)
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
                cc = ctrl_ids[c][0]
                adv = r.get("adversary", "")
                acol = adv_ids[adv][0] if adv else "0.3"
                st, thr = r["status"], panels.num(r["threshold"])
                if st == "crossed" and math.isfinite(thr):
                    lo, hi = panels.num(r["ci_low"]), panels.num(r["ci_high"])
                    lo = min(max(lo if math.isfinite(lo) and lo > 0 else thr, xlim[0]), thr)
                    hi = max(min(hi if math.isfinite(hi) else thr, xlim[1]), thr)
                    ax.errorbar([thr], [y], xerr=[[thr - lo], [hi - thr]], fmt="o", color=cc, ms=4.5, capsize=2.5,
                                elinewidth=1.2, zorder=4)  # fmt: skip
                    _annotate(ax, thr, y, f"{thr:.2f} {adv_names.get(adv, adv)}", acol, xlim, 3)
                else:
                    right = st == "never captures"
                    x = rmax if right else rmin
                    _edge_marker(ax, x * (1.12 if right else 1 / 1.12), y, cc, right, size=6)
                    _annotate(
                        ax, x, y, f"{'>' if right else '<'} {x:.3g} {adv_names.get(adv, adv)}", acol, xlim, 3
                    )
            ax.set_xscale("log")
            ax.set_xlim(*xlim)
            panels.log_ticks(ax.xaxis, panels.nice_ratios(rmin, rmax) or [rmin, rmax])
            ax.set_ylim(len(ctrl) - 0.35, -0.75)
            ax.set_yticks(range(len(ctrl)), [ctrl_names[c] for c in ctrl])
            ax.tick_params(axis="y", length=0)
            ax.grid(axis="x", alpha=0.25, lw=0.5)
            ax.set_title(s)
            if i == rows - 1 or idx + cols >= len(scen):
                ax.xaxis.set_tick_params(labelbottom=True)
                ax.set_xlabel(panels.RATIO_LABEL)
        handles = [
            Line2D([], [], color="0.3", marker="o", ms=4, lw=1.2, label="threshold, 95% CI"),
            Line2D([], [], color="0.3", marker=">", ms=5, ls="none", label="beyond the probed range (grey)"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=2)
        panels.title(fig, "robust threshold: the worst adversary's (named above)")
        return style.save(fig, path)


def _k_of(spec: str) -> tuple[tuple[str, ...], float] | None:
    """``(the spec without k, k)`` of a navfn controller spec, None for any other controller."""
    try:
        name, args, opts = registry.parse_spec(spec)
    except Exception:  # noqa: BLE001 - not a spec this plot can read
        return None
    if name != "navfn":
        return None
    k = float(opts.pop("k", DEFAULT_K))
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
    rmin, rmax = ratio_range
    advs = list(dict.fromkeys(r["adversary"] for r in summary))
    adv_ids, adv_names = style.identities("adversary", advs), style.labels_of(advs)
    names = list(sweeps)
    cols = min(len(names), style.MAX_COLUMNS)
    blocks = math.ceil(len(names) / cols)
    width = style.FULL_WIDTH if cols > 1 else style.COLUMN_WIDTH + 0.6
    handles = [*panels.adversary_handles(advs),
               Line2D([], [], color="k", marker="s", ms=4, lw=1.8, label="every episode")]  # fmt: skip
    leg_cols = panels.legend_columns([str(h.get_label()) for h in handles], width)
    height = blocks * 4.0 + 0.45 + 0.16 * math.ceil(len(handles) / leg_cols) + 0.25
    with style.context():
        fig = panels.figure(width, height)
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
                st, thr = r["status"], panels.num(r["threshold"])
                lo, hi = panels.num(r["ci_low"]), panels.num(r["ci_high"])
                kc = style.navfn_color(k)
                adv = r.get("adversary", "")
                acol = (
                    adv_ids[adv][0] if adv in adv_ids else style.color_of("adversary", adv) if adv else "0.3"
                )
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
                    top.annotate(adv_names.get(adv, adv), (k, y), xytext=(0, 3), textcoords="offset points", ha="center",
                                 va="bottom", color=acol, fontsize=style.MIN_FONT_PT)  # fmt: skip
                elif adv:  # many ks: the names upright, below the interval
                    top.annotate(
                        adv_names.get(adv, adv),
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
            panels.log_ticks(top.yaxis, panels.nice_ratios(rmin, rmax) or [rmin, rmax])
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
                    n = sum(panels.num(x["episodes"]) for x in cells)
                    coll = sum(panels.num(x["collisions"]) for x in cells)
                    tot_c.setdefault(k, [0.0, 0.0])
                    tot_c[k][0] += coll
                    tot_c[k][1] += n
                    if n:
                        xs.append(k)
                        ys.append(coll / n)
                if xs:
                    order = np.argsort(xs)
                    bottom.plot(np.array(xs)[order], np.array(ys)[order], color=adv_ids[a][0],
                                marker=adv_ids[a][1], lw=0.9, ms=2.8, alpha=0.85)  # fmt: skip
            allk = sorted(k for k in tot_c if tot_c[k][1] > 0)
            bottom.plot(
                allk, [tot_c[k][0] / tot_c[k][1] for k in allk], "s-", color="k", lw=1.8, ms=4, zorder=5
            )
            bottom.set_xscale("log")
            bottom.set_xlim(*xlim)
            bottom.set_ylim(-0.03, 1.03)
            bottom.set_xlabel("navigation function k")
            bottom.grid(alpha=0.25, lw=0.5)
            panels.log_ticks(bottom.xaxis, ks, rotate=len(ks) > 4, digits=6)
            if j == 0:
                top.set_ylabel("robust threshold\n(speed ratio, 95% CI)")
                bottom.set_ylabel("collision rate\n(all ratios)")
        fig.legend(handles=handles, loc="outside lower center", ncols=leg_cols, title="adversary")
        panels.title(fig, "robust threshold and collision rate against k")
        return style.save(fig, path)
