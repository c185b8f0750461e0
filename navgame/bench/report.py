"""``report.md``: one page per benchmark output DIR, from its tables and ``meta.json``.

The page leads with the robust threshold (``robust.csv``: per controller and scenario, the largest threshold
over every adversary), then the speed and horizon rule, the run metadata, the plots (drawn by
:mod:`navgame.viz.bench_plots`), the thresholds table (a row per scenario and controller, a column per
adversary), the per-start critical ratios (critical mode: censoring, non-monotone starts, agreement with the
grid fit), the decomposition of the failures into collisions and timeouts, and the capture / collision rates
by speed ratio. :func:`threshold_lines` and :func:`robust_lines` give the thresholds as terminal text.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from navgame.bench.blocks import blocks_markdown
from navgame.bench.files import atomic_write, read_csv
from navgame.bench.robust import headline, learned_vs_scripted

__all__ = [
    "CROSSPLAY_RATIOS",
    "crossplay_rows",
    "report_markdown",
    "write_report",
    "interval_text",
    "threshold_text",
    "threshold_lines",
    "robust_lines",
]


def _unique(vals: list[str]) -> list[str]:
    return list(dict.fromkeys(vals))


def _f(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def interval_text(
    st: str, thr: float, lo: float, hi: float, rmin: float, rmax: float, short: bool = False
) -> str:
    """A threshold in words: ``2.24 [2.00, 2.50]``, or ``not reached (...)`` (``short``: ``never (> 8)``). An
    interval end beyond the swept ratios (0 or inf, or a logistic bootstrap's extrapolation) reads ``<MIN`` or
    ``>MAX``: the sweep says nothing about where it lies out there."""
    if st != "crossed":
        bound = f"< {rmin:g}" if st == "always captures" else f"> {rmax:g}"
        if short:
            return f"{'always' if st == 'always captures' else 'never'} ({bound})"
        return f"not reached ({st}: threshold {bound})"
    tol = 1e-9  # a config's rounded ratio against the computed one
    los = f"{lo:.2f}" if lo > 0 and not lo < rmin * (1 - tol) else f"<{rmin:g}"
    his = f"{hi:.2f}" if math.isfinite(hi) and not hi > rmax * (1 + tol) else f">{rmax:g}"
    return f"{thr:.2f} [{los}, {his}]"


def threshold_text(t: dict[str, str]) -> str:
    """A ``thresholds.csv`` row's grid fit in words: ``2.24 [2.00, 2.50]`` or ``not reached (...)``."""
    vals = (_f(t["threshold"]), _f(t["ci_low"]), _f(t["ci_high"]), _f(t["ratio_min"]), _f(t["ratio_max"]))
    return interval_text(t["status"], *vals)


def _headline_text(t: dict[str, str], short: bool = True) -> str:
    """A ``thresholds.csv`` row's headline threshold (per-start median in critical mode) in words."""
    st, thr, lo, hi, _m = headline(t)
    return interval_text(st, thr, lo, hi, _f(t["ratio_min"]), _f(t["ratio_max"]), short)


def _robust_text(r: dict[str, str], th: list[dict[str, str]]) -> str:
    """A ``robust.csv`` row's threshold in words (the range from the matching thresholds rows)."""
    rng = next(t for t in th if t["controller"] == r["controller"] and t["scenario"] == r["scenario"])
    vals = (_f(r["threshold"]), _f(r["ci_low"]), _f(r["ci_high"]), _f(rng["ratio_min"]), _f(rng["ratio_max"]))
    return interval_text(r["status"], *vals, short=True)


def robust_lines(out: Path) -> list[str]:
    """The robust thresholds of the output DIR ``out`` (``robust.csv``) as lines of text (for the terminal)."""
    rob = read_csv(Path(out) / "robust.csv")
    th = read_csv(Path(out) / "thresholds.csv")
    lines = [
        "robust threshold (largest over every adversary: above it the robot beat every adversary we have):"
    ]
    for r in rob:
        lines.append(
            f"  {r['scenario']:<10s} {r['controller']:<16s} {_robust_text(r, th):<28s} attained by "
            f"{r['adversary']} ({r['method']}, {r['adversaries']} adversaries)"
        )
    return lines


def threshold_lines(out: Path) -> list[str]:
    """One line of text per threshold of the output DIR ``out`` (for the terminal): the headline threshold
    (the median per-start critical ratio in critical mode, else the grid fit)."""
    th = read_csv(Path(out) / "thresholds.csv")
    lines = ["capture-failure threshold (speed ratio where capture probability = 50%, 95% CI):"]
    for t in th:
        lines.append(
            f"  {t['scenario']:<10s} {t['controller']:<16s} {t['adversary']:<24s} {_headline_text(t, False)}"
        )
    return lines


def _thr_short(t: dict[str, str]) -> str:
    """A ``thresholds.csv`` row's grid fit, short."""
    vals = (_f(t["threshold"]), _f(t["ci_low"]), _f(t["ci_high"]), _f(t["ratio_min"]), _f(t["ratio_max"]))
    return interval_text(t["status"], *vals, short=True)


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")
    out = ["| " + " | ".join(map(esc, header)) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(map(esc, r)) + " |" for r in rows]
    return "\n".join(out)


def _pct(x: str) -> str:
    v = _f(x)
    return f"{100 * v:.0f} %" if math.isfinite(v) else "-"


def _robust_section(th: list[dict[str, str]], rob: list[dict[str, str]]) -> list[str]:
    rows = [
        [r["scenario"], r["controller"], _robust_text(r, th), r["adversary"], r["adversaries"], r["method"]]
        for r in rob
    ]
    return [
        "## Robust threshold",
        "",
        "Above this speed ratio the robot beat every adversary we have: per scenario and controller, the largest "
        "capture-failure threshold over every adversary of the suite (*never* beats any crossed value, which "
        "beats *always*), with the attaining adversary's 95 % interval (`robust.csv`).",
        "",
        _md_table(
            ["scenario", "controller", "robust threshold [95% CI]", "attained by", "adversaries", "method"],
            rows,
        ),  # fmt: skip
        "",
    ]


def _learned_section(th: list[dict[str, str]]) -> list[str]:
    rows = learned_vs_scripted(th)
    if not rows:
        return []
    table = [
        [r["scenario"], r["controller"], f"{_robust_text(r['learned'], th)} ({r['learned']['adversary']})",
         f"{_robust_text(r['scripted'], th)} ({r['scripted']['adversary']})", r["learned_matches"]]
        for r in rows
    ]  # fmt: skip
    return [
        "## Learned vs scripted adversaries",
        "",
        "The robust threshold over the learned adversaries alone (`ppo:` models) against that over the scripted "
        "ones: does the best learned adversary match the best scripted one?",
        "",
        _md_table(["scenario", "controller", "best learned", "best scripted", "learned >= scripted"], table),
        "",
    ]


def _seeds_section(rows: list[dict[str, str]]) -> list[str]:
    def val(x: str) -> str:
        v = _f(x)
        return "> max" if v == math.inf else f"{v:.3g}"

    table = [
        [r["variant"], r["scenario"], r["against"], r["metric"], f"{val(r['iqm'])} [{val(r['ci_low'])}, "
         f"{val(r['ci_high'])}]", r["seeds"], r["per_seed"]]
        for r in rows
    ]  # fmt: skip
    return [
        "## Across training seeds",
        "",
        "Learned robots and adversaries listed with several training seeds (`seed-N` in their specs): the "
        "interquartile mean across seeds with its 95 % bootstrap interval (seeds resampled; rliable's "
        "conventions), rates pooled per seed over the ratios >= 1 (`seeds.csv`).",
        "",
        _md_table(["variant", "scenario", "against", "metric", "IQM [95% CI]", "seeds", "per seed"], table),
        "",
    ]


CROSSPLAY_RATIOS = (2.0, 4.0)
"""Speed ratios of the cross-play capture-rate tables (the suite's nearest ratios are used)."""


def crossplay_rows(summary: list[dict[str, str]], ratio: float) -> tuple[float, list[str], list[list[str]]]:
    """The cross-play table at the suite's ratio nearest ``ratio``: (that ratio, adversaries, rows of
    [scenario, controller, "capture % [lo, hi]" per adversary])."""
    ratios = sorted({_f(r["speed_ratio"]) for r in summary})
    near = min(ratios, key=lambda x: abs(math.log(x / ratio)))
    advs = _unique([r["adversary"] for r in summary])
    cells: dict[tuple[str, str], dict[str, str]] = {}
    for r in summary:
        if _f(r["speed_ratio"]) == near:
            cells.setdefault((r["scenario"], r["controller"]), {})[r["adversary"]] = (
                f"{100 * _f(r['capture_rate']):.0f} [{100 * _f(r['capture_lo']):.0f}, {100 * _f(r['capture_hi']):.0f}]"
            )
    rows = [[s, c, *(d.get(a, "") for a in advs)] for (s, c), d in cells.items()]
    return near, advs, rows


def _crossplay_section(summary: list[dict[str, str]], th: list[dict[str, str]]) -> list[str]:
    lines = [
        "## Cross-play",
        "",
        "Which adversary breaks which robot: the robot's capture rate (%, Wilson 95 % interval) against each "
        "adversary at fixed speed ratios (lower: the adversary is stronger), and the thresholds above. Figure: "
        "`crossplay.png`.",
        "",
    ]
    for ratio in CROSSPLAY_RATIOS:
        near, advs, rows = crossplay_rows(summary, ratio)
        lines += [
            f"Capture rate at speed ratio {near:g}:",
            "",
            _md_table(["scenario", "controller", *advs], rows),
            "",
        ]
    return lines


def _rule_section(meta: dict[str, Any]) -> list[str]:
    rule = meta.get("horizon_rule")
    if not isinstance(rule, dict):
        return []
    rows = []
    for name, r in rule.items():
        if isinstance(r, dict):
            rows.append([name, f"{r['v_robot_max']:g}", "v_robot / r", f"{r['horizon_steps']} x {r['dt']:g} s = "
                         f"{r['horizon_s']:g} s", f"{r['crossing_s']:g} s", f"{r['horizon_crossings']:g}"])  # fmt: skip
    return [
        "## Speed and horizon rule",
        "",
        f"{str(rule.get('rule', '')).capitalize()}. The crossing is the longest unobstructed one, 2 rho0 / v_robot.",
        "",
        _md_table(
            ["scenario", "v_robot (rho0/s)", "v_obstacle", "horizon", "crossing", "horizon / crossing"], rows
        ),
        "",
    ]


def _critical_section(th: list[dict[str, str]]) -> list[str]:
    crit = [t for t in th if t.get("critical_status")]
    if not crit:
        return []
    rows = []
    for t in crit:
        rows.append([t["scenario"], t["controller"], t["adversary"], t["starts"], t["n_always"], t["n_never"],
                     t["n_nonmonotone"], _headline_text(t), f"{_f(t['dkw_eps']):.3f}", _thr_short(t),
                     t["intervals_agree"], t["critical_episodes"]])  # fmt: skip
    n_nm = sum(int(t["n_nonmonotone"]) for t in crit)
    n_st = sum(int(t["starts"]) for t in crit)
    nm_cells = [f"{t['scenario']} / {t['controller']} / {t['adversary']}: {t['n_nonmonotone']}" for t in crit
                if int(t["n_nonmonotone"])]  # fmt: skip
    agree = sum(t["intervals_agree"] == "True" for t in crit)
    return [
        "## Per-start critical ratios",
        "",
        "Each start's critical ratio by bisection in log ratio (`critical.csv`); the median over the starts "
        "with its distribution-free order-statistic 95 % interval; *always* / *never*: starts captured at the "
        "smallest ratio / not captured at the largest (censored); DKW: half-width of the simultaneous band of "
        "the capture curve; grid fit: the logistic fit on the probe ratios of the same starts; agree: whether "
        f"the two intervals overlap ({agree} of {len(crit)} cells).",
        "",
        _md_table(
            [
                "scenario",
                "controller",
                "adversary",
                "starts",
                "always",
                "never",
                "non-monotone",
                "median [95% CI]",
                "DKW eps",
                "grid fit",
                "agree",
                "episodes",
            ],
            rows,
        ),  # fmt: skip
        "",
        f"Non-monotone starts (a capture at or below a ratio where the start failed): {n_nm} of {n_st}; their "
        "critical ratio is the ratio above which every evaluation captured, and the capture curve takes their "
        "grid outcomes as they are (resolved on the grid)."
        + (" Per cell: " + "; ".join(nm_cells) + "." if nm_cells else ""),
        "",
    ]


def _failure_section(th: list[dict[str, str]]) -> list[str]:
    rows = [
        [t["scenario"], t["controller"], t["adversary"], t["failures"], _pct(t["collision_share"]),
         _pct(t["timeout_share"]), t["failures_below"], _pct(t["collision_share_below"]),
         _pct(t["timeout_share_below"])]
        for t in th
    ]  # fmt: skip
    return [
        "## Failures: collision or timeout",
        "",
        "How the failures (episodes not captured) split into collisions and timeouts (blocked), over every ratio "
        "and at the ratios below the threshold (the headline threshold of the thresholds table; every ratio "
        "when it is never reached, none when it is always); `failure_shares.png` draws them by ratio (pooled "
        "over the adversaries).",
        "",
        _md_table(
            [
                "scenario",
                "controller",
                "adversary",
                "failures",
                "collision",
                "timeout",
                "failures below",
                "collision below",
                "timeout below",
            ],
            rows,
        ),  # fmt: skip
        "",
    ]


def report_markdown(
    out: Path,
    summary: list[dict[str, str]],
    th: list[dict[str, str]],
    meta: dict[str, Any],
    robust: list[dict[str, str]] | None = None,
) -> str:
    """``report.md`` of the output DIR ``out``: the robust thresholds first, the rule, run metadata, the plots,
    the thresholds, the per-start critical ratios, the failure decomposition and the rates."""
    name = meta.get("name", out.name)
    lines = [f"# navgame bench: {name}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    if robust:
        lines += _robust_section(th, robust)
    if (out / "seeds.csv").is_file():
        lines += _seeds_section(read_csv(out / "seeds.csv"))
    lines += _learned_section(th)
    if (out / "blocks.csv").is_file():
        lines += blocks_markdown(read_csv(out / "blocks.csv"))
    lines += _rule_section(meta)
    ratios = sorted({_f(r["speed_ratio"]) for r in summary})
    n_eps = _unique([r["episodes"] for r in summary])
    inv = meta.get("invocations", [])
    wall = sum(_f(str(i.get("wall_s", "nan"))) for i in inv) if inv else math.nan
    v = meta.get("versions", {})
    meta_rows = [
        ["mode", str(meta.get("mode", "grid"))],
        ["cells", f"{len(summary)} (episodes per cell: {', '.join(n_eps)})"],
        ["speed ratios", ", ".join(f"{r:g}" for r in ratios)],
        ["episodes", str(meta.get("episodes_total", sum(int(r["episodes"]) for r in summary)))],
    ]
    if meta.get("episodes_simulated"):
        meta_rows.append(["episodes simulated", f"{meta['episodes_simulated']} (with the bisection rounds)"])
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
    if (out / "robust_threshold.png").is_file():
        lines += [
            "## Robust thresholds",
            "",
            "Each robot's robust threshold (the worst adversary's, named; 95 % interval; triangles: beyond the "
            "probed range), a panel per scenario.",
            "",
            "![robust threshold per robot and scenario](robust_threshold.png)",
            "",
        ]
    if (out / "threshold_vs_k.png").is_file():
        lines += [
            "## Threshold against k",
            "",
            "Robust threshold (95 % interval; arrows: not reached) and collision rate against the navigation "
            "function's k, a panel per scenario.",
            "",
            "![robust threshold vs k](threshold_vs_k.png)",
            "",
        ]
    lines += [
        "## Capture rate",
        "",
        "![capture rate vs speed ratio](capture_vs_ratio.png)",
        "",
        "![cross-play: capture rate of each robot against each adversary](crossplay.png)",
        "",
        "## Collision rate",
        "",
        "![collision rate vs speed ratio](collision_vs_ratio.png)",
        "",
        "## Failures by outcome",
        "",
        "![collision and timeout rates vs speed ratio](failure_shares.png)",
        "",
        "## Capture-failure thresholds",
        "",
        "Speed ratio at which the capture probability crosses 50 %. Critical mode: the median per-start "
        "critical ratio with its order-statistic interval; grid mode: maximum-likelihood logistic fit in "
        "log(speed ratio) over every episode, 95 % percentile bootstrap interval (starts resampled, the same "
        "set at every ratio). *Not reached*: every ratio above 50 % (always captures) or below (never captures).",
        "",
    ]
    advs = _unique([t["adversary"] for t in th])
    tp: dict[tuple[str, str], dict[str, str]] = {}
    notes = []
    for t in th:
        tp.setdefault((t["scenario"], t["controller"]), {})[t["adversary"]] = _headline_text(t)
        if t["status"] == "crossed" and t.get("note"):
            notes.append(f"- {t['scenario']} / {t['controller']} / {t['adversary']} (grid fit): {t['note']}")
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
    lines += _crossplay_section(summary, th)
    lines += _critical_section(th)
    lines += _failure_section(th)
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
        "Files: `robust.csv`, `episodes.csv` (one row per episode; critical mode: the probe ratios), "
        "`critical.csv` (critical mode: one row per start), `summary.csv` (per cell, Wilson intervals, median "
        "time to capture), `thresholds.csv`, `meta.json`. Column definitions: `navgame.bench.sweep` module "
        "docstring.",
        "",
    ]
    return "\n".join(lines)


def write_report(
    out: Path,
    summary: list[dict[str, str]],
    th: list[dict[str, str]],
    meta: dict[str, Any],
    robust: list[dict[str, str]] | None = None,
) -> Path:
    """Write ``out/report.md`` (atomically) from the rows of ``summary.csv``, ``thresholds.csv``,
    ``meta.json`` (:func:`navgame.bench.files.read_tables`) and ``robust.csv``; returns its path."""
    path = Path(out) / "report.md"
    atomic_write(path, report_markdown(Path(out), summary, th, meta, robust))
    return path
