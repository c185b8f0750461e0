"""The README's and the docs' results tables, made from finished runs (``results/``) and nothing else.

``python -m navgame.bench.headline results/redteam README.md`` rewrites the block between the README's
``<!-- redteam-table:start -->`` and ``<!-- redteam-table:end -->`` markers; ``--check`` exits 1 (naming the
difference) when the README's block is not what the results give, which is how CI keeps the two equal. With
``--compare REFERENCE CANDIDATE`` it writes the comparison of two adversaries of a run
(:func:`comparison_table`) between the ``<!-- joint-table:start -->`` and ``<!-- joint-table:end -->``
markers instead: ``python -m navgame.bench.headline results/redteam_joint README.md --compare
portfolio_snare ppo:training/models/redteam_joint.zip``. With ``--robust NAME`` it writes the run's robust
thresholds (:func:`robust_table`) between ``<!-- NAME-robust:start -->`` and ``<!-- NAME-robust:end -->``:
``python -m navgame.bench.headline results/quick docs/benchmark.md --robust quick``. With ``--thresholds NAME``
it writes every adversary's capture-failure threshold per robot and scenario (:func:`thresholds_table`) between
``<!-- NAME-thresholds:start -->`` and ``<!-- NAME-thresholds:end -->``. With ``--seeds NAME`` it writes the
learned robots across their training seeds (:func:`seeds_table`, from ``seeds.csv``) between ``<!--
NAME-seeds:start -->`` and ``<!-- NAME-seeds:end -->``.

Per robot: its robust threshold (the largest capture-failure threshold over the suite's adversaries, with the
attaining adversary's 95 % interval), the adversary that attains it, and ``redteam``'s capture rate at the
contested ratios 2.83-8 with the captures and episodes behind it (from ``summary.csv``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from navgame.bench.files import atomic_write, read_csv
from navgame.bench.report import threshold_text

__all__ = [
    "START",
    "END",
    "JOINT",
    "table_markers",
    "headline_table",
    "comparison_table",
    "robust_markers",
    "robust_table",
    "thresholds_markers",
    "thresholds_table",
    "seeds_markers",
    "seeds_table",
    "replace_block",
    "main",
]

START = "<!-- redteam-table:start -->"
END = "<!-- redteam-table:end -->"


def table_markers(name: str) -> tuple[str, str]:
    """The markers of a comparison table (:func:`comparison_table`), e.g. ``<!-- joint-table:start -->``."""
    return f"<!-- {name}-table:start -->", f"<!-- {name}-table:end -->"


JOINT = table_markers("joint")
"""The markers of the learned red team's table (:func:`comparison_table` of ``results/redteam_joint``)."""
_RATIOS = (2.82842712475, 4.0, 5.65685424949, 8.0)


def headline_table(results: Path, adversary: str = "redteam") -> str:
    """The markdown table of ``results`` (a bench output folder: robust.csv, thresholds.csv, summary.csv)."""
    robust = read_csv(results / "robust.csv")
    th = read_csv(results / "thresholds.csv")
    summary = read_csv(results / "summary.csv")
    bounds = {(t["controller"], t["scenario"]): t for t in th}
    head = ["robot", "robust threshold [95 % CI]", "attained by"] + [
        f"`{adversary}` capture at {r:.3g}" for r in _RATIOS
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in robust:
        b = bounds.get((r["controller"], r["scenario"]), {})
        txt = threshold_text(
            {"ratio_min": b.get("ratio_min", "nan"), "ratio_max": b.get("ratio_max", "nan"), **r}
        )
        cells = [f"`{r['controller']}`", f"**{txt}**", f"`{r['adversary']}`"]
        for ratio in _RATIOS:
            row = next(
                (s for s in summary if s["controller"] == r["controller"] and s["adversary"] == adversary
                 and s["scenario"] == r["scenario"] and abs(float(s["speed_ratio"]) - ratio) < 1e-6),
                None,
            )  # fmt: skip
            cells.append(
                "-"
                if row is None
                else f"{float(row['capture_rate']):.2f} ({row['captures']}/{row['episodes']})"
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_table(results: Path, reference: str, candidate: str) -> str:
    """Per robot and scenario of ``results``: the capture-failure thresholds of ``reference`` and ``candidate``
    (adversary specs of the run) with their 95 % intervals, and where the candidate's point lies against the
    reference's interval."""
    th = read_csv(results / "thresholds.csv")
    rows = {(t["controller"], t["scenario"], t["adversary"]): t for t in th}
    head = ["robot", "scenario", f"`{reference}`", f"`{candidate}`", "learned vs search"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (ctrl, scen, adv), ref in rows.items():
        if adv != reference or (ctrl, scen, candidate) not in rows:
            continue
        cand = rows[(ctrl, scen, candidate)]
        lines.append(
            f"| `{ctrl}` | {scen} | {threshold_text(ref)} | {threshold_text(cand)} | {_verdict(ref, cand)} |"
        )
    return "\n".join(lines)


def _verdict(ref: dict[str, str], cand: dict[str, str]) -> str:
    """Where the candidate's threshold lies against the reference's interval (a larger threshold is a
    stronger adversary); a threshold outside the sweep counts as its end."""

    def point(t: dict[str, str]) -> float:
        st = t["status"]
        if st == "always captures":
            return float(t["ratio_min"])
        if st == "never captures":
            return float(t["ratio_max"]) * 1.0001
        return float(t["threshold"])

    c = point(cand)
    if ref["status"] != "crossed":
        r = point(ref)
        return "equal (both at the sweep's end)" if abs(c - r) < 1e-9 else ("above" if c > r else "below")
    lo, hi = float(ref["ci_low"]), float(ref["ci_high"])
    return (
        "inside its interval" if lo <= c <= hi else ("above its interval" if c > hi else "below its interval")
    )


def robust_markers(name: str) -> tuple[str, str]:
    """The markers of a suite's robust-threshold table (:func:`robust_table`), e.g. ``<!-- quick-robust:start
    -->``."""
    return f"<!-- {name}-robust:start -->", f"<!-- {name}-robust:end -->"


def robust_table(results: Path) -> str:
    """The robust thresholds of a finished run (``robust.csv``): a row per robot, a column per scenario, each
    cell the threshold with its 95 % interval and the adversary that attains it."""
    robust = read_csv(results / "robust.csv")
    th = read_csv(results / "thresholds.csv")
    bounds = {(t["controller"], t["scenario"]): t for t in th}
    scenarios = list(dict.fromkeys(r["scenario"] for r in robust))
    robots = list(dict.fromkeys(r["controller"] for r in robust))
    cell = {(r["controller"], r["scenario"]): r for r in robust}
    lines = ["| robot | " + " | ".join(scenarios) + " |", "|" + "---|" * (len(scenarios) + 1)]
    for ctrl in robots:
        cells = [f"`{ctrl}`"]
        for scen in scenarios:
            r = cell.get((ctrl, scen))
            if r is None:
                cells.append("-")
                continue
            b = bounds.get((ctrl, scen), {})
            txt = threshold_text(
                {"ratio_min": b.get("ratio_min", "nan"), "ratio_max": b.get("ratio_max", "nan"), **r}
            )
            cells.append(f"**{txt}** (`{r['adversary']}`)")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def thresholds_markers(name: str) -> tuple[str, str]:
    """The markers of a run's per-adversary threshold table (:func:`thresholds_table`), e.g. ``<!--
    redteam_joint_seeds-thresholds:start -->``."""
    return f"<!-- {name}-thresholds:start -->", f"<!-- {name}-thresholds:end -->"


def thresholds_table(results: Path) -> str:
    """Every adversary's capture-failure threshold of a finished run (``thresholds.csv``): a row per robot and
    scenario, a column per adversary (in the run's order), each cell the threshold with its 95 % interval."""
    th = read_csv(results / "thresholds.csv")
    adversaries = list(dict.fromkeys(t["adversary"] for t in th))
    cells = {(t["controller"], t["scenario"], t["adversary"]): t for t in th}
    keys = list(dict.fromkeys((t["controller"], t["scenario"]) for t in th))
    head = ["robot", "scenario"] + [f"`{adv}`" for adv in adversaries]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for ctrl, scen in keys:
        row = [f"`{ctrl}`", scen]
        for adv in adversaries:
            t = cells.get((ctrl, scen, adv))
            row.append("-" if t is None else threshold_text(t))
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def seeds_markers(name: str) -> tuple[str, str]:
    """The markers of a run's across-seeds table (:func:`seeds_table`), e.g. ``<!-- robots-seeds:start -->``."""
    return f"<!-- {name}-seeds:start -->", f"<!-- {name}-seeds:end -->"


SEED_METRICS = ("capture_rate", "collision_rate", "robust_threshold")
"""The columns of :func:`seeds_table`, metrics of ``seeds.csv`` (:mod:`navgame.bench.seeds`)."""


def seeds_table(results: Path) -> str:
    """The controllers listed with several training seeds in a finished run (``seeds.csv``): a row per variant
    and scenario, each metric's interquartile mean across the seeds with its 95 % bootstrap interval (rates
    pooled per seed over the ratios >= 1), and the robust threshold and the collisions against static and
    random obstacles (where the run has them) of each seed, in seed order. A threshold beyond the sweep's
    ratios reads ``> MAX`` (never captured), one below them ``< MIN`` (always captured)."""
    rows = [r for r in read_csv(results / "seeds.csv") if r["role"] == "controller"]
    summary = read_csv(results / "summary.csv")
    th = read_csv(results / "thresholds.csv")
    lo_r = min((float(t["ratio_min"]) for t in th), default=float("nan"))
    hi_r = max((float(t["ratio_max"]) for t in th), default=float("nan"))

    def num(x: str, rate: bool) -> str:
        v = float(x)
        if rate:
            return f"{v:.3f}"
        return f"> {hi_r:.3g}" if v == float("inf") else (f"< {lo_r:.3g}" if v == 0 else f"{v:.2f}")

    safety = [a for a in ("static", "random") if any(s["adversary"] == a for s in summary)]
    head = (
        ["robot (seeds)", "scenario"] + [m.replace("_", " ") for m in SEED_METRICS] + ["threshold per seed"]
    )
    if safety:
        head.append(f"collisions vs {' + '.join(safety)} per seed")
    metric = {(r["variant"], r["scenario"], r["metric"]): r for r in rows}
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for variant, scen in dict.fromkeys((r["variant"], r["scenario"]) for r in rows):
        first = next(r for r in rows if r["variant"] == variant and r["scenario"] == scen)
        cells = [f"`{variant}` ({', '.join(first['seeds'].split())})", scen]
        for m in SEED_METRICS:
            r = metric.get((variant, scen, m))
            rate = m != "robust_threshold"
            cells.append(
                "-" if r is None
                else f"{num(r['iqm'], rate)} [{num(r['ci_low'], rate)}, {num(r['ci_high'], rate)}]"
            )  # fmt: skip
        r = metric.get((variant, scen, "robust_threshold"))
        cells.append("-" if r is None else ", ".join(num(v, False) for v in r["per_seed"].split()))
        if safety:
            counts = []
            for seed in first["seeds"].split():
                spec = variant.replace("seed-*", f"seed-{seed}")
                cells_of = [s for s in summary if s["controller"] == spec and s["scenario"] == scen
                            and s["adversary"] in safety and float(s["speed_ratio"]) >= 1.0]  # fmt: skip
                counts.append(
                    (sum(int(s["collisions"]) for s in cells_of), sum(int(s["episodes"]) for s in cells_of))
                )
            total = {n for _c, n in counts}
            of = f" (of {total.pop()})" if len(total) == 1 else ""
            cells.append(", ".join(str(c) for c, _n in counts) + of)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def replace_block(text: str, block: str, markers: tuple[str, str] = (START, END)) -> str:
    """``text`` with the lines between the markers replaced by ``block`` (ValueError if the markers are
    missing or out of order)."""
    start, end = markers
    a, b = text.find(start), text.find(end)
    if a < 0 or b < a:
        raise ValueError(f"the README needs the markers {start} and {end}, in this order")
    return text[: a + len(start)] + "\n" + block + "\n" + text[b:]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("results", type=Path, help="a finished red-team run, e.g. results/redteam")
    p.add_argument("readme", type=Path, help="the README to rewrite (or check)")
    p.add_argument(
        "--check", action="store_true", help="exit 1 if the README's table differs from the results"
    )
    p.add_argument(
        "--compare",
        nargs=2,
        metavar=("REFERENCE", "CANDIDATE"),
        help="write the comparison table of two adversaries of the run between the NAME-table markers "
        "(--name) instead (e.g. portfolio_snare ppo:training/models/redteam_joint.zip)",
    )
    p.add_argument("--name", default="joint", help="the markers of --compare's table (default joint)")
    p.add_argument(
        "--robust",
        metavar="NAME",
        help="write the run's robust-threshold table between the NAME-robust markers instead (e.g. quick)",
    )
    p.add_argument(
        "--thresholds",
        metavar="NAME",
        help="write every adversary's threshold per robot and scenario between the NAME-thresholds markers "
        "instead (e.g. redteam_joint_seeds)",
    )
    p.add_argument(
        "--seeds",
        metavar="NAME",
        help="write the learned robots across their training seeds (seeds.csv) between the NAME-seeds markers "
        "instead (e.g. robots)",
    )
    a = p.parse_args(argv)
    try:
        text = a.readme.read_text()
        if a.compare:
            new = replace_block(text, comparison_table(a.results, *a.compare), table_markers(a.name))
        elif a.thresholds:
            new = replace_block(text, thresholds_table(a.results), thresholds_markers(a.thresholds))
        elif a.seeds:
            new = replace_block(text, seeds_table(a.results), seeds_markers(a.seeds))
        elif a.robust:
            new = replace_block(text, robust_table(a.results), robust_markers(a.robust))
        else:
            new = replace_block(text, headline_table(a.results))
    except (OSError, ValueError, KeyError) as exc:
        print(f"headline: error: {exc}", file=sys.stderr)
        return 2
    if a.check:
        if new != text:
            print(f"headline: {a.readme}'s table differs from {a.results}; run the same command without "
                  "--check", file=sys.stderr)  # fmt: skip
            return 1
        return 0
    atomic_write(a.readme, new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
