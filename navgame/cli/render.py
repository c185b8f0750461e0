"""``navgame render``: draw a scenario run (snapshot grid, animation, phi(t))."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path
from typing import Any

from navgame.cli import Command, check_output_file
from navgame.game.scenarios import make as make_scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame render``."""
    parser.add_argument("scenario", help="scenario name (`navgame scenarios` lists them)")
    parser.add_argument(
        "--out", default=None, help="snapshot grid PNG (default: SCENARIO.png; missing folders are created)"
    )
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


def check_animation(path: Path | None) -> None:
    """A one-line ``ValueError`` now, before any simulation, if the animation ``path`` cannot be written:
    not ``.gif`` / ``.mp4``, or ``.mp4`` without ``ffmpeg`` on the PATH (the fix: a ``.gif``, or install it)."""
    if path is None:
        return
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"--gif {str(path)!r}: an animation is a .gif or an .mp4 file; end the name in .gif")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError(
            f"--gif {str(path)!r}: writing an .mp4 needs ffmpeg, which is not on the PATH; write a .gif "
            "instead, or install ffmpeg (e.g. apt install ffmpeg, conda install ffmpeg)"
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
    phi_path = None if args.no_phi else Path(args.phi) if args.phi else out.with_name(f"{out.stem}_phi.png")
    gif = Path(args.gif) if args.gif else None
    check_animation(gif)
    outputs = [p for p in (out, phi_path, gif) if p is not None]
    for option, path in (("--out", out), ("--phi", phi_path), ("--gif", gif)):
        check_output_file(path, option)  # before the rollout: a bad path costs no simulation
    ck: float | None = None
    if args.contours is not None:
        ck = sc.params.report_k if args.contours == 0.0 else float(args.contours)
    from navgame.viz.phi import plot_phi  # matplotlib only when drawing
    from navgame.viz.render import animate, record, snapshot_grid

    traj = record(sc, adversary=args.adversary, seed=args.seed, max_steps=args.steps, capture_ends=not track)
    for path in outputs:  # missing folders are created, as `navgame bench --out` creates its DIR
        path.parent.mkdir(parents=True, exist_ok=True)
    written = [snapshot_grid(traj, traj.params, out, n=args.panels, contours_k=ck)]
    if phi_path is not None:
        written.append(plot_phi(traj, phi_path, noise=args.noise))
    written = [v for w in written for v in ((w, w.with_suffix(".pdf")) if w.suffix == ".png" else (w,))]
    if gif is not None:
        written.append(animate(traj, traj.params, gif, contours_k=ck))
    for w in written:
        print(f"wrote {w}")
    print(traj.describe())
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run, simulates=True)
