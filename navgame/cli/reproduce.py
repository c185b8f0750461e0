"""``navgame reproduce DIR``: rerun a sample of a finished sweep's chunks here and compare them row by row.

The check behind ``results/``: ``navgame reproduce results/redteam --cells 6 --jobs 2`` reruns six chunks
of the committed run drawn at random, at the current code, and prints each chunk's verdict (``same``,
``outcomes``, ``differs``, ``skipped``; :mod:`navgame.bench.reproduce`) and a summary line. Exit status 0
when every chunk that ran gave the recorded outcomes, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys

from navgame.bench.reproduce import VERDICTS, ChunkCheck, reproduce
from navgame.bench.tables import csv_text
from navgame.cli import Command

__all__ = ["COMMAND", "add_arguments", "run"]


def _cells(text: str) -> int | None:
    if text == "all":
        return None
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"--cells takes a count >= 1 or 'all', got {text!r}")
    return n


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame reproduce``."""
    p.add_argument("dir", metavar="DIR", help="a finished navgame bench run, e.g. results/redteam")
    p.add_argument(
        "--cells",
        type=_cells,
        default=4,
        metavar="N|all",
        help="chunks to rerun, drawn at random (default 4; 'all' reruns the whole sweep)",
    )
    p.add_argument(
        "--match",
        default=None,
        metavar="TEXT",
        help="only chunks whose controller, adversary or scenario contains TEXT",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random draw of chunks (default 0)")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes (default 1)")


def _line(c: ChunkCheck) -> str:
    if c.verdict == "skipped":
        return f"skipped   {c.cell}: {c.reason}"
    if c.verdict == "outcomes":
        return f"outcomes  {c.cell}: {c.rows} rows, same outcomes and steps; floats differ by <= {c.max_float_diff:.1e} (relative)"
    if c.verdict == "differs":
        assert c.first is not None
        old, new = c.first
        why = f" ({c.reason})" if c.reason else ""
        return f"DIFFERS   {c.cell}: recorded {csv_text(None, [old]).strip()} / rerun {csv_text(None, [new]).strip()}{why}"
    return f"same      {c.cell}: {c.rows} rows"


def run(args: argparse.Namespace) -> int:
    """``navgame reproduce DIR``."""
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    rep = reproduce(
        args.dir,
        cells=args.cells,
        match=args.match,
        seed=args.seed,
        jobs=args.jobs,
        on_check=lambda c: print(_line(c), flush=True),
    )
    code = (
        "the same code"
        if rep.code == rep.recorded_code
        else f"code {rep.code} (the run's: {rep.recorded_code})"
    )
    models = (
        ""
        if rep.fingerprint == rep.recorded_fingerprint
        else "; note: the config's fingerprint differs from the run's (it covers the model files, the package "
        "version and the chunk format; the rows are what counts)"
    )
    counts = ", ".join(f"{rep.count(v)} {v}" for v in VERDICTS if rep.count(v))
    print(
        f"navgame reproduce: {args.dir}: {len(rep.checks)} of {rep.chunks_total} chunks rerun at {code}{models}: "
        f"{counts}",
        file=sys.stderr,
    )
    return 0 if rep.ok else 1


COMMAND = Command(
    help="",
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; nothing is written, so there is nothing to resume: run it again",
    simulates=True,
)
