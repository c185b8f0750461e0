"""``navgame plot DIR``: redraw a benchmark's plots and ``report.md`` from its CSVs alone.

Reads ``DIR/summary.csv`` and ``DIR/thresholds.csv`` (and ``DIR/meta.json`` for the run metadata, if it is
there) as written by :func:`navgame.bench.sweep.run_sweep`, and writes ``capture_vs_ratio.png`` and
``collision_vs_ratio.png`` (:mod:`navgame.viz.bench_plots`) and ``report.md`` (:mod:`navgame.bench.report`).
``navgame bench`` does the same after every sweep.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from navgame.bench.files import read_tables
from navgame.bench.report import write_report
from navgame.cli import Command
from navgame.viz.bench_plots import draw_bench_plots

__all__ = ["COMMAND", "add_arguments", "render", "run"]


def render(out: str | os.PathLike[str]) -> list[Path]:
    """Write the two PNGs and ``report.md`` into the output DIR ``out`` from its CSVs; returns the paths."""
    outp = Path(out)
    summary, thresholds, meta = read_tables(outp)
    paths = draw_bench_plots(outp, summary, thresholds)
    paths.append(write_report(outp, summary, thresholds, meta))
    return paths


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame plot``."""
    p.add_argument("dir", metavar="DIR", help="output directory of `navgame bench` (holds summary.csv)")


def run(args: argparse.Namespace) -> int:
    """``navgame plot DIR``."""
    for p in render(args.dir):
        print(p)
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
