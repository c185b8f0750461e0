"""``navgame curves``: learning curves of training runs across seeds, from their TensorBoard logs, as a PNG
(and PDF) in the project's figure style.

Each ``RUN`` is a directory written by ``navgame train-robot`` or ``navgame train-adversary`` with ``--seeds``
(``RUN/seed-N/tb/...``) or a single run (``RUN/tb/...``). Per tag (default: the rollout capture and collision
rates), every seed is a thin line and the interquartile mean across seeds (on the steps all seeds logged,
linearly interpolated) a thick one, a colour per run::

    navgame curves runs/robot_plain runs/robot_nf --out docs/robot_curves.png

The same numbers are in TensorBoard: ``tensorboard --logdir runs/robot_plain``.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from numpy.typing import NDArray
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from navgame.bench.files import check_writable
from navgame.bench.seeds import iqm
from navgame.cli import Command
from navgame.viz import style
from navgame.viz.world import agg_figure
from training import commands

__all__ = ["read_scalars", "seed_runs", "plot_curves", "COMMAND"]

DEFAULT_TAGS = ("rollout/capture_rate", "rollout/collision_rate")


def seed_runs(run: str | Path) -> dict[str, Path]:
    """``{"seed-N": DIR}`` of a ``--seeds`` run directory, or ``{"": DIR}`` for a single run; ValueError if
    neither holds TensorBoard logs."""
    root = Path(run)
    seeds = {p.name: p for p in sorted(root.glob("seed-*"), key=lambda p: int(p.name[5:] or 0)) if p.is_dir()}
    found = seeds or {"": root}
    found = {k: v for k, v in found.items() if any((v / "tb").rglob("events.out.tfevents.*"))}
    if not found:
        raise ValueError(f"no TensorBoard logs under {str(root)!r} (expected RUN/seed-N/tb/ or RUN/tb/)")
    return found


def read_scalars(run_dir: Path, tag: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(steps, values) of ``tag`` over every event file of ``run_dir/tb`` (resumed runs continue a log)."""
    pts: dict[int, float] = {}
    for f in sorted((run_dir / "tb").rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            for e in acc.Scalars(tag):
                pts[int(e.step)] = float(e.value)
    steps = np.array(sorted(pts), dtype=np.float64)
    return steps, np.array([pts[int(s)] for s in steps], dtype=np.float64)


def plot_curves(
    runs: Sequence[str | Path], out: str | Path, tags: Sequence[str] = DEFAULT_TAGS
) -> list[Path]:
    """Draw the learning curves of ``runs`` (module docstring) into ``out``; returns the files written."""
    with style.context():  # an Agg figure: no pyplot, no global backend change
        fig = agg_figure((style.FULL_WIDTH, 2.6), matplotlib.rcParams["figure.dpi"])
        fig.set_layout_engine("constrained")
        axes = fig.subplots(1, len(tags), squeeze=False)
        colors = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
        for i, run in enumerate(runs):
            color = colors[i % len(colors)]
            seeds = seed_runs(run)
            for ax, tag in zip(axes[0], tags):
                curves = [read_scalars(d, tag) for d in seeds.values()]
                curves = [c for c in curves if len(c[0])]
                for steps, vals in curves:
                    ax.plot(steps, vals, color=color, lw=0.6, alpha=0.35)
                if not curves:
                    continue
                end = min(c[0][-1] for c in curves)
                grid = np.linspace(max(c[0][0] for c in curves), end, 100)
                stack = np.array([np.interp(grid, s, v) for s, v in curves])
                label = f"{Path(run).name} (IQM of {len(curves)} seed{'s' * (len(curves) > 1)})"
                ax.plot(grid, [iqm(col) for col in stack.T], color=color, lw=1.8, label=label)
        for ax, tag in zip(axes[0], tags):
            ax.set_xlabel("training steps")
            ax.set_ylabel(tag.split("/")[-1].replace("_", " "))
            if tag.endswith(
                "_rate"
            ):  # rates share the unit interval; rewards and losses keep their own range
                ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:
            ncol = min(len(handles), 3) if sum(map(len, labels)) < 100 else 1  # long labels: one per line
            fig.legend(handles, labels, loc="outside lower center", ncol=ncol, frameon=False)
        paths = style.save(fig, out)
    return paths


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", help="run directories (RUN/seed-N/tb or RUN/tb)")
    p.add_argument(
        "--out", required=True, help="the figure, e.g. docs/robot_curves.png (a PDF is written beside)"
    )
    p.add_argument(
        "--tags",
        default=",".join(DEFAULT_TAGS),
        help=f"comma-separated TensorBoard scalar tags (default {','.join(DEFAULT_TAGS)})",
    )


def run(args: argparse.Namespace) -> int:
    for r in args.runs:
        seed_runs(r)  # every run has logs, before any drawing
    check_writable(Path(args.out).parent)
    for p in plot_curves(args.runs, args.out, [t for t in args.tags.split(",") if t.strip()]):
        print(p)
    return 0


COMMAND = Command(
    help=commands.CURVES.help,
    add_arguments=add_arguments,
    run=run,
)
