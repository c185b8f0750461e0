"""``navgame bench``: run (or resume) a benchmark sweep, then draw its plots and write its report.

The sweep, its output files and their columns: :mod:`navgame.bench.sweep`; the config keys and the packaged
suites (``quick``, ``default``, ``baselines``): :mod:`navgame.bench.config`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from navgame.bench.config import BenchConfig, load_config, load_suite, parse_config, validate
from navgame.bench.files import check_writable, lock_dir
from navgame.bench.report import robust_lines, threshold_lines
from navgame.bench.sweep import run_sweep
from navgame.cli import Command
from navgame.cli.plot import render

__all__ = ["COMMAND", "add_arguments", "config_from_args", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame bench``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick suite (a few minutes on 2 cores)")
    g.add_argument(
        "--config",
        metavar="FILE|NAME",
        help="TOML grid (see benchmarks/default.toml), or a packaged suite: quick, default, baselines",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default runs/bench or runs/bench-NAME)")
    p.add_argument(
        "--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)"
    )
    p.add_argument("--seed", type=int, default=None, metavar="S", help="base seed (overrides the config)")
    p.add_argument(
        "--force",
        action="store_true",
        help="discard every chunk and result in DIR first (chunks of the same cells and code are otherwise reused)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="run the chunks in local processes (default) or as Ray tasks (pip install -e '.[ray]')",
    )
    p.add_argument(
        "--address", default=None, help="Ray cluster address for --backend ray (default: local Ray)"
    )


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """The config named by ``--quick`` / ``--config`` (default: the full suite), with ``--seed`` applied."""
    if args.config:
        cfg = load_config(args.config)
    else:
        cfg = load_suite("quick" if args.quick else "default")
    if args.seed is not None:
        d = cfg.to_dict()
        d["seed"] = args.seed
        cfg = parse_config(d, name=cfg.name)
    return cfg


def run(args: argparse.Namespace) -> int:
    """``navgame bench``."""
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    cfg = config_from_args(args)
    if args.address and args.backend != "ray":
        raise ValueError("--address is for --backend ray")
    validate(cfg)  # every spec builds before anything is printed or created
    out = args.out or ("runs/bench" if cfg.name == "default" else f"runs/bench-{cfg.name}")
    check_writable(Path(out))
    cells = cfg.total_episodes // cfg.episodes
    what = f"{cfg.total_episodes} episodes ({cells} cells x {cfg.episodes})"
    if cfg.mode == "critical":
        groups = len(list(cfg.groups()))
        what = f"critical ratios of {groups * cfg.episodes} starts ({groups} cells x {cfg.episodes}; {what} on the probe grid)"
    with lock_dir(Path(out)):  # at once if another bench writes DIR; held over the sweep and the plots
        print(f"navgame bench: {cfg.name}: {what} -> {out}", file=sys.stderr)
        progress = not args.no_progress and sys.stderr.isatty()  # a bar for a terminal, not for a log file
        meta = run_sweep(
            cfg,
            out,
            jobs=args.jobs,
            force=args.force,
            progress=progress,
            backend=args.backend,
            address=args.address,
        )
        render(out, command="navgame bench")  # a figure that fails is a warning: the results are kept
    last = meta["invocations"][-1]
    eps = last["episodes_per_s"]
    speed = f", {eps:.0f} episodes/s" if eps else ""
    print(
        f"navgame bench: done in {last['wall_s']:.1f} s ({last['episodes_run']} episodes run, "
        f"{last['episodes_reused']} reused{speed}); see {out}/report.md",
        file=sys.stderr,
    )
    print(f"navgame bench: wall time {last['wall_s']:.1f} s")
    for line in threshold_lines(Path(out)):
        print(line)
    for line in robust_lines(Path(out)):  # the headline, last
        print(line)
    return 0


COMMAND = Command(
    help="",
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished chunks are kept: run the same command again to resume",
    simulates=True,
)
