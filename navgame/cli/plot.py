"""``navgame plot DIR``: redraw a benchmark's plots and ``report.md`` from its CSVs alone.

Reads ``DIR/summary.csv`` and ``DIR/thresholds.csv`` (and ``DIR/meta.json`` for the run metadata, if it is
there) as written by :func:`navgame.bench.sweep.run_sweep`, recomputes ``robust.csv`` from the thresholds
(:mod:`navgame.bench.robust`), and writes the plots (:mod:`navgame.viz.bench_plots`, each a PNG and a PDF:
``capture_vs_ratio``, ``collision_vs_ratio``, ``failure_shares``, ``crossplay``, ``robust_threshold``,
``threshold_vs_k`` for a k sweep) and
``report.md`` (:mod:`navgame.bench.report`), then prints the robust thresholds. ``navgame bench`` does the
same after every sweep.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from navgame.bench.files import atomic_write, read_tables
from navgame.bench.report import robust_lines, write_report
from navgame.bench.robust import ROBUST_COLUMNS, robust_rows
from navgame.bench.tables import csv_text
from navgame.cli import Command

__all__ = ["COMMAND", "add_arguments", "render", "run"]


def render(
    out: str | os.PathLike[str], *, failed: list[str] | None = None, command: str = "navgame plot"
) -> list[Path]:
    """Write ``robust.csv``, ``report.md`` and the plots into the output DIR ``out`` from its CSVs; returns the
    paths.

    The tables and the report come first and never depend on a figure: a figure that fails is a one-line
    warning on stderr (naming it and ``navgame plot DIR``, which redraws it), its stem is appended to
    ``failed``, and the other figures are still drawn; ``report.md`` is then rewritten to link the figures
    that exist."""
    from navgame.viz.bench_plots import draw_bench_plots  # matplotlib when drawing, not at `navgame --help`

    outp = Path(out)
    summary, thresholds, meta = read_tables(outp)
    robust = robust_rows(thresholds)
    atomic_write(
        outp / "robust.csv", csv_text(ROBUST_COLUMNS, [[r[c] for c in ROBUST_COLUMNS] for r in robust])
    )
    write_report(outp, summary, thresholds, meta, robust)  # before any figure: a failing one cannot lose it

    def warn(stem: str, exc: Exception) -> None:
        if failed is not None:
            failed.append(stem)
        why = (str(exc).strip().splitlines() or [""])[0]
        print(
            f"{command}: warning: figure {stem} failed ({type(exc).__name__}: {why}); the tables and "
            f"report.md are kept; redraw it with `navgame plot {outp}`",
            file=sys.stderr,
        )

    figures = draw_bench_plots(outp, summary, thresholds, robust, on_error=warn)
    return [outp / "robust.csv", *figures, write_report(outp, summary, thresholds, meta, robust)]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame plot``."""
    p.add_argument("dir", metavar="DIR", help="output directory of `navgame bench` (holds summary.csv)")


def run(args: argparse.Namespace) -> int:
    """``navgame plot DIR``: exits 1 when a figure could not be drawn (the others, the tables and
    ``report.md`` are written)."""
    failed: list[str] = []
    for p in render(args.dir, failed=failed):
        print(p)
    for line in robust_lines(Path(args.dir)):
        print(line)
    return 1 if failed else 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
