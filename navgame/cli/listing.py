"""``navgame list [scenarios|adversaries|controllers|motions]``: registered names, options and one-line docs."""

from __future__ import annotations

import argparse

from navgame import registry
from navgame.cli import Command
from navgame.game import scenarios  # registers the scenarios and, through navgame.policies, the policies

_KINDS = {
    "scenarios": "scenario",
    "adversaries": "adversary",
    "controllers": "controller",
    "motions": "motion",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``navgame list [KIND]``."""
    p.add_argument("kind", nargs="?", choices=sorted(_KINDS), help="what to list (default: everything)")


def _fmt_default(v: object) -> str:
    return "" if v is None else f"={v:g}" if isinstance(v, float) else f"={v}"


def run(args: argparse.Namespace) -> int:
    """Print each kind's entries: ``name  source  summary`` and its options."""
    kinds = [args.kind] if getattr(args, "kind", None) else list(_KINDS)
    for plural in kinds:
        kind = _KINDS[plural]
        print(f"{plural}:")
        for e in registry.entries(kind):
            print(f"  {e.name:16s} {e.summary()}" + ("" if e.source == "navgame" else f"  [{e.source}]"))
            try:
                opts = registry.options_of(e.load())
            except Exception as exc:  # noqa: BLE001 - a listing must not die on one broken plug-in
                print(f"      (unavailable: {exc})")
                continue
            if opts and kind != "scenario":
                print("      options: " + ", ".join(f"{n}{_fmt_default(d)}" for n, d, _ in opts))
    return 0


def run_scenarios(args: argparse.Namespace) -> int:
    """``navgame scenarios``: each scenario with its size, default ratio and what it shows."""
    for name in scenarios.names():
        sc = scenarios.make(name)
        print(f"{name:12s} m={sc.params.m} n={sc.params.n} ratio={sc.speed_ratio:g}  {sc.shows}")
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
SCENARIOS = Command(help="", add_arguments=lambda p: None, run=run_scenarios)
