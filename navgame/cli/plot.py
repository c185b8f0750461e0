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
from pathlib import Path

from navgame.bench.files import atomic_write, read_tables
from navgame.bench.report import robust_lines, write_report
from navgame.bench.robust import ROBUST_COLUMNS, robust_rows
from navgame.bench.tables import csv_text
from navgame.cli import Command
from navgame.viz.bench_plots import draw_bench_plots

__all__ = ["COMMAND", "add_arguments", "render", "run"]


def render(out: str | os.PathLike[str]) -> list[Path]:
    """Write ``robust.csv``, the plots and ``report.md`` into the output DIR ``out`` from its CSVs; returns the
    paths."""
    outp = Path(out)
    summary, thresholds, meta = read_tables(outp)
    robust = robust_rows(thresholds)
    atomic_write(
        outp / "robust.csv", csv_text(ROBUST_COLUMNS, [[r[c] for c in ROBUST_COLUMNS] for r in robust])
    )
    paths = [outp / "robust.csv", *draw_bench_plots(outp, summary, thresholds, robust)]
    paths.append(write_report(outp, summary, thresholds, meta, robust))
    return paths


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame plot``."""
    p.add_argument("dir", metavar="DIR", help="output directory of `navgame bench` (holds summary.csv)")


def run(args: argparse.Namespace) -> int:
    """``navgame plot DIR``."""
    for p in render(args.dir):
        print(p)
    for line in robust_lines(Path(args.dir)):
        print(line)
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
