"""``navgame evaluate SPEC``: one robot or adversary against a suite's standard opponents, beside its references.

A robot (a controller spec: ``navfn:k=4``, ``ppo:PATH``, a plug-in ``module:Class``) plays every adversary of
the suite (default ``redteam``: the red team and its references); an adversary plays every robot of the suite.
Same starts, ratios, horizon and rule as the suite (its held-out seed), so the rows compare with the suite's
own results. The output folder is a normal bench folder (``episodes.csv``, ``summary.csv``,
``thresholds.csv``, ``robust.csv``, ``blocks.csv``, ``report.md``, figures, ``meta.json``; resumable) plus
``evaluate.md``: the new rows beside the reference rows of ``--reference DIR`` (a finished run of the same
suite; default the committed ``results/SUITE`` of the checkout, else ``runs/bench-SUITE``) where it exists.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from navgame import registry
from navgame.bench.config import load_config, parse_config, validate
from navgame.bench.files import atomic_write, check_writable, lock_dir, read_csv
from navgame.bench.report import threshold_text
from navgame.bench.sweep import run_sweep
from navgame.cli import Command
from navgame.cli.plot import render
from navgame.policies.learned import PACKAGE_ROOT

__all__ = ["COMMAND", "add_arguments", "run", "kind_of"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame evaluate``."""
    p.add_argument(
        "spec", help="a controller (robot) or adversary spec: navfn:k=4, ppo:PATH, module:Class, ..."
    )
    p.add_argument(
        "--as",
        dest="kind",
        choices=["robot", "adversary"],
        default=None,
        help="what SPEC is (needed when it builds as both, e.g. ppo:PATH; default: what it builds as)",
    )
    p.add_argument(
        "--suite", default="redteam", metavar="NAME|FILE", help="the opponents' suite (default redteam)"
    )
    p.add_argument(
        "--episodes", type=int, default=None, metavar="N", help="starts per cell (default: the suite's)"
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default runs/evaluate-SUITE-SPEC)")
    p.add_argument(
        "--reference",
        metavar="DIR",
        default=None,
        help="a finished run of the suite (default: the checkout's results/SUITE, else runs/bench-SUITE)",
    )
    p.add_argument(
        "--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)"
    )
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local", help="local processes or Ray tasks"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def kind_of(spec: str, kind: str | None) -> str:
    """``"robot"`` or ``"adversary"``: ``kind`` if given, else what ``spec`` builds as (one-line errors)."""
    errors = {}
    ok = []
    for k, reg in (("robot", "controller"), ("adversary", "adversary")):
        if kind not in (None, k):
            continue
        try:
            registry.build(reg, spec)
            ok.append(k)
        except (ValueError, TypeError, OSError, registry.RegistryError) as exc:
            errors[k] = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if len(ok) == 1:
        return ok[0]
    if not ok:
        why = "; ".join(f"as a {k}: {e}" for k, e in errors.items())
        raise ValueError(f"cannot build {spec!r} ({why})")
    raise ValueError(
        f"{spec!r} builds as a robot and as an adversary; say which with --as robot or --as adversary"
    )


def _slug(spec: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=-]+", "_", spec).strip("_")[:80] or "spec"


def run(args: argparse.Namespace) -> int:
    """``navgame evaluate``."""
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    if args.episodes is not None and args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    kind = kind_of(args.spec, args.kind)
    suite = load_config(args.suite)
    d = suite.to_dict()
    d["controllers" if kind == "robot" else "adversaries"] = [args.spec]
    if args.episodes is not None:
        d["episodes"] = args.episodes
        d["chunk_size"] = min(int(d["chunk_size"]), args.episodes)
    cfg = parse_config(d, name=f"evaluate-{suite.name}")
    validate(cfg)
    out = Path(args.out or f"runs/evaluate-{suite.name}-{_slug(args.spec)}")
    check_writable(out)
    ref = Path(args.reference) if args.reference else default_reference(suite.name)
    with lock_dir(out, "navgame evaluate"):
        print(
            f"navgame evaluate: {args.spec} ({kind}) against the {suite.name} suite -> {out}", file=sys.stderr
        )
        progress = not args.no_progress and sys.stderr.isatty()
        run_sweep(cfg, out, jobs=args.jobs, progress=progress, backend=args.backend)
        render(out, command="navgame evaluate")
        bounds = {"ratio_min": str(min(cfg.speed_ratios)), "ratio_max": str(max(cfg.speed_ratios))}
        text = evaluate_markdown(out, ref, kind, suite.episodes == cfg.episodes, bounds)
        atomic_write(out / "evaluate.md", text)
    print(text, end="")
    return 0


def default_reference(suite: str) -> Path:
    """The reference run of a suite: the committed ``results/SUITE`` beside the package (a checkout), else the
    user's own ``runs/bench-SUITE``."""
    committed = PACKAGE_ROOT / "results" / suite
    return committed if (committed / "robust.csv").is_file() else Path(f"runs/bench-{suite}")


def evaluate_markdown(out: Path, ref: Path, kind: str, same_starts: bool, bounds: dict[str, str]) -> str:
    """``evaluate.md``: the evaluated spec's rows (a robot's robust threshold per scenario; an adversary's
    threshold per robot) beside the reference run's robust thresholds; ``bounds``: the sweep's ratio range."""
    mine = read_csv(out / ("robust.csv" if kind == "robot" else "thresholds.csv"))
    have_ref = (ref / "robust.csv").is_file()
    lines = [
        f"# navgame evaluate: {kind}",
        "",
        "| | robot | scenario | threshold [95 % CI] | attained by |",
        "|---|---|---|---|---|",
    ]
    for r in mine:
        who = f"`{r['adversary']}`" if kind == "robot" else "(this adversary)"
        lines.append(
            f"| **new** | `{r['controller']}` | {r['scenario']} | {threshold_text({**bounds, **r})} | {who} |"
        )
    if have_ref:
        for r in read_csv(ref / "robust.csv"):
            txt = threshold_text({**bounds, **r})
            lines.append(
                f"| reference | `{r['controller']}` | {r['scenario']} | {txt} | `{r['adversary']}` |"
            )
    note = (
        f"Reference rows: robust thresholds of `{ref}` (the suite's own run)."
        if have_ref
        else f"No reference run at `{ref}`: run `navgame bench --config SUITE --out {ref}`, or pass --reference."
    )
    if not same_starts:
        note += " --episodes differs from the suite's: fewer starts, wider intervals than the reference rows."
    return "\n".join(lines + ["", note, ""])


COMMAND = Command(
    help="",
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; finished chunks are kept: run the same command again to resume",
    simulates=True,
)
