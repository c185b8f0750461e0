"""The ``navgame`` command. Each subcommand lives in its module (``add_arguments`` + ``run``)."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# (subcommand, module, one-line help)
SUBCOMMANDS = [
    (
        "bench",
        "navgame.bench.sweep",
        "run the benchmark sweep: capture-failure threshold vs speed ratio (main job)",
    ),
    ("plot", "navgame.bench.plot", "redraw a benchmark's plots and report from its CSVs"),
    (
        "certify",
        "navgame.certify.tuning",
        "tuning certificate of a world: Tables 1-2 bounds, provable and empirical k",
    ),
    (
        "render",
        "navgame.viz.render",
        "draw a scenario run: snapshot grid (Figs. 3-5), animation, phi(t) (Fig. 7)",
    ),
    ("train-adversary", "training.adversary", "train PPO obstacles against the navigation-function robot"),
    ("train-robot", "baselines.train_robot", "train the PPO robot baseline against scripted obstacles"),
    ("scenarios", "navgame.cli", "list the scenarios with what each shows"),
]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``navgame scenarios`` takes no arguments."""


def run(args: argparse.Namespace) -> int:
    """List scenarios."""
    from navgame.game import scenarios

    for name in scenarios.names():
        sc = scenarios.make(name)
        print(f"{name:12s} m={sc.params.m} n={sc.params.n} ratio={sc.speed_ratio:g}  {sc.shows}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="navgame",
        description="navgame: red-team the provably safe navigation-function robot with adversarial "
        "obstacles. Start with `navgame bench --quick`; `navgame COMMAND --help` explains each command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module, help_ in SUBCOMMANDS:
        sp = sub.add_parser(name, help=help_, description=help_)
        sp.set_defaults(_module=module)
        try:
            mod = importlib.import_module(module)
        except Exception as exc:  # noqa: BLE001 - a broken optional subcommand must not take the others down
            sp.set_defaults(_import_error=str(exc))
            continue
        if not hasattr(mod, "add_arguments"):
            sp.set_defaults(_import_error=f"{module} has no command-line interface yet")
            continue
        mod.add_arguments(sp)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``navgame`` console script."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    if getattr(args, "_import_error", None):
        print(f"navgame {args.command}: unavailable ({args._import_error})", file=sys.stderr)
        return 2
    mod = importlib.import_module(args._module)
    try:
        return int(mod.run(args) or 0)
    except (ValueError, FileNotFoundError, TypeError) as exc:
        print(f"navgame {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
