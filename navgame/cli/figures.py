"""``navgame figures``: regenerate every figure of the paper (and, with ``--bench``, the benchmark's headline
figures) into one directory, each as a PNG with a PDF beside it.

=========================  ======================================================================================
file                       what it is
=========================  ======================================================================================
``fig3.png``               Fig. 3: snapshot grid of ``fig3`` (nominal start): back-off from the closing gap, pass
``fig4.png``               Fig. 4: ``fig4`` at speed ratio 3 (the paper's nominal start)
``fig5.png``               Fig. 5: ``fig5`` at speed ratio 2 (the paper's nominal start)
``fig4_swarm4.png``        Figs. 4-5 with the calibrated four-obstacle swarm (``swarm4``, nominal start): through
``fig5_swarm4.png``        at ratio 3, blocked for the whole 60 s at ratio 2 (the two-obstacle ``fig5`` does not
                           block: ``docs/calibration.md``)
``fig6.png``               Fig. 6: ``sphero_lab`` in tracking mode (60 s), snapshot grid in cm
``fig7_phi.png``           Fig. 7: phi(t) of ``sphero_lab`` (tracking), noiseless and from noisy measurements
``fig3_phi.png`` ...       phi(t) of Figs. 3-5
``phi_fig4.png``           phi's contours on fig4's start with its critical points (:mod:`navgame.viz.certificate`)
``bench_<name>/*.png``     with ``--bench DIR``: the figures :mod:`navgame.viz.bench_plots` draws from DIR's tables
                           (capture and collision vs ratio, failures, cross-play, robust threshold, threshold
                           vs k), into a folder named after its suite (``meta.json``) or DIR
=========================  ======================================================================================
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from navgame.bench.files import read_tables
from navgame.bench.robust import robust_rows
from navgame.certify import certify
from navgame.cli import Command
from navgame.core.world import SphereWorld
from navgame.game.scenarios import make
from navgame.viz import bench_plots
from navgame.viz.certificate import plot_certificate
from navgame.viz.phi import plot_phi
from navgame.viz.render import animate, record, snapshot_grid

PAPER: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("fig3", "fig3", {}),
    ("fig4", "fig4", {"nominal": True, "jitter": 0.0}),
    ("fig5", "fig5", {"nominal": True, "jitter": 0.0}),
    ("fig4_swarm4", "swarm4", {"nominal": True, "jitter": 0.0, "speed_ratio": 3.0}),
    ("fig5_swarm4", "swarm4", {"nominal": True, "jitter": 0.0, "speed_ratio": 2.0}),
    ("fig6", "sphero_lab", {"jitter": 0.0}),
)
"""(file stem, scenario, overrides) of the paper's snapshot figures; scenarios with ``tracking`` run in
tracking mode."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame figures``."""
    parser.add_argument("--out", default="docs", help="directory to write the figures into (default docs/)")
    parser.add_argument(
        "--bench",
        nargs="+",
        default=None,
        metavar="DIR",
        help="benchmark output directories (with summary.csv, thresholds.csv) whose headline figures to redraw",
    )
    parser.add_argument(
        "--noise",
        type=float,
        default=2.0,
        metavar="CM",
        help="Fig. 7's measurement noise, standard deviation in cm (default 2)",
    )
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0: the nominal starts)")
    parser.add_argument("--gif", action="store_true", help="also write an animation of each snapshot figure")


def _paper_figures(out: Path, noise: float, seed: int, gif: bool) -> list[Path]:

    written: list[Path] = []
    for stem, name, overrides in PAPER:
        sc = make(name, **overrides)
        traj = record(sc, seed=seed, capture_ends=not sc.tracking)
        written.append(snapshot_grid(traj, None, out / f"{stem}.png"))
        if sc.tracking:
            written.append(plot_phi(traj, out / "fig7_phi.png", noise=noise))
        else:
            written.append(plot_phi(traj, out / f"{stem}_phi.png"))
        if gif:
            written.append(animate(traj, None, out / f"{stem}.gif"))
        print(traj.describe())
    return written


def _contours(out: Path) -> list[Path]:

    sc = make("fig4")
    p = sc.params
    assert sc.obstacles is not None and sc.target is not None
    world = SphereWorld(
        p.rho0,
        np.asarray(sc.obstacles, np.float64).reshape(p.m, p.n),
        np.asarray(p.obstacle_radii),
        np.asarray(sc.target, np.float64),
        p.target_radius,
    )
    cert = certify(world, empirical=False)
    plot_certificate(cert, sc.k, out / "phi_fig4.png", title="fig4's nominal start")
    return [out / "phi_fig4.png"]


def _bench_figures(dirs: list[str], out: Path) -> list[Path]:
    """Each benchmark directory's headline figures (capture vs ratio, cross-play, failures, robust threshold,
    threshold vs k), redrawn from its CSVs into ``out/bench_NAME``: NAME is the suite's name from its
    ``meta.json`` (``bench_default``, ``bench_redteam``), else the directory's name."""

    written: list[Path] = []
    used: set[str] = set()
    for d in dirs:
        bench = Path(d)
        if not bench.is_dir():
            raise FileNotFoundError(f"--bench {bench}: no such benchmark directory")
        summary, thresholds, meta = read_tables(bench)
        name = str(meta.get("name") or bench.name)
        name = bench.name if name in used else name
        used.add(name)
        dest = out / f"bench_{name}"
        dest.mkdir(parents=True, exist_ok=True)
        written += bench_plots.draw_bench_plots(dest, summary, thresholds, robust_rows(thresholds) or None)
    return written


def run(args: argparse.Namespace) -> int:
    """``navgame figures``: write every figure into ``--out``, print the paths."""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a directory")
    if not (args.noise >= 0):
        raise ValueError(f"--noise must be a standard deviation >= 0, got {args.noise}")
    for d in args.bench or []:
        if not Path(d).is_dir():
            raise FileNotFoundError(f"--bench {d}: no such benchmark directory")
    out.mkdir(parents=True, exist_ok=True)
    written = _paper_figures(out, args.noise, args.seed, args.gif)
    written += _contours(out)
    if args.bench:
        written += _bench_figures(args.bench, out)
    shown = set()
    for w in written:
        for f in (w, w.with_suffix(".pdf")) if w.suffix == ".png" else (w,):
            if f not in shown and (f == w or f.exists()):
                shown.add(f)
                print(f"wrote {f}")
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run)
