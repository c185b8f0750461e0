"""``navgame render``: draw a scenario run (snapshot grid, animation, phi(t))."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from navgame.cli import Command, check_output_file
from navgame.game.scenarios import make as make_scenario
from navgame.viz.render import animate, plot_phi, record, snapshot_grid


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame render``."""
    parser.add_argument("scenario", help="scenario name (`navgame scenarios` lists them)")
    parser.add_argument("--out", default=None, help="snapshot grid PNG (default: SCENARIO.png)")
    parser.add_argument("--gif", default=None, help="also write an animation (.gif, or .mp4 with ffmpeg)")
    parser.add_argument("--phi", default=None, help="phi(t) plot (default: <out stem>_phi.png)")
    parser.add_argument("--no-phi", action="store_true", help="do not write the phi(t) plot")
    parser.add_argument(
        "--adversary", default=None, help="adversary spec, e.g. 'swarm:nu1=3' (default: the scenario's)"
    )
    parser.add_argument("--speed-ratio", type=float, default=None, help="v_robot_max / v_obstacle_max")
    parser.add_argument("--k", type=float, default=None, help="the navigation function's k")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument("--steps", type=int, default=None, help="stop after this many steps")
    parser.add_argument("--panels", type=int, default=8, help="number of snapshot panels (default 8)")
    parser.add_argument(
        "--contours",
        nargs="?",
        type=float,
        const=0.0,
        default=None,
        metavar="K",
        help="draw phi contours (at k = K; without K at the scenario's report_k)",
    )
    parser.add_argument(
        "--track",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="tracking mode: the episode goes on after the first capture to the horizon (default: the "
        "scenario's `tracking` flag, on for sphero_lab)",
    )
    parser.add_argument(
        "--noise",
        type=float,
        default=None,
        metavar="CM",
        help="also draw phi recomputed from positions measured with Gaussian noise of this standard deviation "
        "(world units: cm in the lab), beside the noiseless curve (Fig. 7)",
    )


def run(args: argparse.Namespace) -> int:
    """``navgame render``: roll out, write the grid (and phi(t), the animation), print paths and outcome."""

    overrides: dict[str, Any] = {}
    if args.speed_ratio is not None:
        overrides["speed_ratio"] = args.speed_ratio
    if args.k is not None:
        overrides["k"] = args.k
    sc = make_scenario(args.scenario, **overrides)
    track = sc.tracking if args.track is None else bool(args.track)
    if args.noise is not None and not (args.noise >= 0):
        raise ValueError(f"--noise must be a standard deviation >= 0, got {args.noise}")
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    out = Path(args.out) if args.out else Path(f"{sc.name}.png")
    if out.suffix.lower() != ".png":
        raise ValueError(f"--out must be a .png file, got {out}")
    for option, path in (("--out", out), ("--phi", None if args.no_phi else args.phi), ("--gif", args.gif)):
        check_output_file(path, option)  # before the rollout
    ck: float | None = None
    if args.contours is not None:
        ck = sc.params.report_k if args.contours == 0.0 else float(args.contours)
    traj = record(sc, adversary=args.adversary, seed=args.seed, max_steps=args.steps, capture_ends=not track)
    written = [snapshot_grid(traj, traj.params, out, n=args.panels, contours_k=ck)]
    if not args.no_phi:
        phi_path = Path(args.phi) if args.phi else out.with_name(f"{out.stem}_phi.png")
        written.append(plot_phi(traj, phi_path, noise=args.noise))
    written = [v for w in written for v in ((w, w.with_suffix(".pdf")) if w.suffix == ".png" else (w,))]
    if args.gif:
        written.append(animate(traj, traj.params, args.gif, contours_k=ck))
    for w in written:
        print(f"wrote {w}")
    print(traj.describe())
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
