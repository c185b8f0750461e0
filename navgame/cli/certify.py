"""``navgame certify [SCENARIO_OR_FILE]``: the tuning certificate of a world (Tables 1-2 bounds, provable and
empirical ``k``), as text, JSON (``--json``) or a picture of ``phi`` and its critical points (``--plot``)."""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from navgame.certify import Certificate, certify
from navgame.cli import Command, check_output_file
from navgame.core.world import SphereWorld
from navgame.game import scenarios


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame certify``."""
    p.add_argument(
        "source",
        nargs="?",
        metavar="SCENARIO_OR_FILE",
        help="a scenario name (`navgame scenarios` lists them) or a JSON file of a world (SphereWorld.to_dict "
        "keys); default fig4",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--scenario",
        default=None,
        help="certify a scenario's nominal start world (default fig4; `navgame scenarios` lists them)",
    )
    src.add_argument(
        "--world",
        help="a world as JSON (SphereWorld.to_dict keys) or the path of a JSON file holding one",
    )
    p.add_argument("--seed", type=int, default=0, help="start seed for scenarios without a nominal start")
    p.add_argument("--zeta", type=float, default=None, help="zeta of B.6 in (0, 1); default: from the world")
    p.add_argument("--no-empirical", action="store_true", help="skip the numerical critical-point check")
    p.add_argument("--k-max", type=float, default=4096, help="largest k of the empirical check")
    p.add_argument("--n-starts", type=int, default=256, help="random starts per k of the empirical check")
    p.add_argument(
        "--json",
        metavar="PATH",
        nargs="?",
        const="-",
        help="also write the certificate(s) as JSON (no PATH: stdout)",
    )
    p.add_argument(
        "--plot", metavar="PNG", help="draw phi's contours and the critical points found (2-D worlds)"
    )
    p.add_argument("--plot-k", type=float, default=None, help="k of the --plot picture (default: provable k)")


def _cli_world(args: argparse.Namespace) -> tuple[str, SphereWorld]:
    """The world to certify and its title: from SCENARIO_OR_FILE, ``--scenario`` or ``--world``."""
    source = getattr(args, "source", None)
    if source and (args.world or args.scenario):
        raise ValueError("give the world either as SCENARIO_OR_FILE or with --scenario/--world, not both")
    if source and source not in scenarios.names():
        args.world = source
    elif source:
        args.scenario = source
    if args.world:
        text = args.world
        if not text.lstrip().startswith("{"):
            try:
                with open(text, encoding="utf-8") as fh:
                    text = fh.read()
            except FileNotFoundError:
                raise FileNotFoundError(
                    f"{text!r} is neither a scenario ({', '.join(scenarios.names())}) nor a world JSON file"
                ) from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"the world JSON is malformed ({exc}); expected SphereWorld.to_dict keys"
            ) from exc
        if not isinstance(data, dict):
            raise ValueError("the world JSON must be an object with SphereWorld.to_dict keys")
        return "world", SphereWorld.from_dict(data)

    sc = scenarios.make(args.scenario or "fig4")
    p = sc.params
    if sc.obstacles is not None and sc.target is not None:
        obst, targ = np.asarray(sc.obstacles, np.float64).reshape(p.m, p.n), np.asarray(sc.target, np.float64)
    else:
        _, o, t = sc.sample_start([args.seed])
        obst, targ = o[0], t[0]
    radii = np.asarray(p.obstacle_radii, np.float64)
    return f"scenario {sc.name}", SphereWorld(p.rho0, obst, radii, targ, p.target_radius)


def run(args: argparse.Namespace) -> int:
    """``navgame certify``: print the certificate; the world scaled to ``rho0 = 1`` too when ``rho0 != 1``.

    The bounds are not scale-invariant (nor is ``phi``; the simulator evaluates ``phi`` on the world scaled
    to ``rho0 = 1``), so for ``rho0 != 1`` both are reported and the empirical check runs on the scaled
    world, the one the controller uses.
    """
    check_output_file(getattr(args, "plot", None), "--plot")  # before any work
    check_output_file(getattr(args, "json", None), "--json")
    what, world = _cli_world(args)
    kw: dict[str, Any] = {"zeta": args.zeta, "k_max_empirical": args.k_max, "n_starts": args.n_starts}
    certs: dict[str, Certificate] = {}
    if world.rho0 != 1.0:
        r0 = world.rho0
        scaled = SphereWorld(
            1.0,
            world.obstacle_centers / r0,
            world.obstacle_radii / r0,
            world.target_center / r0,
            world.target_radius / r0,
        )
        certs[f"{what}, own units (rho0 = {r0:g})"] = certify(world, empirical=False, **kw)
        certs[f"{what}, scaled to rho0 = 1"] = certify(scaled, empirical=not args.no_empirical, **kw)
    else:
        certs[what] = certify(world, empirical=not args.no_empirical, **kw)
    for title, cert in certs.items():
        print(f"== {title}")
        print(cert.summary())
    if getattr(args, "plot", None):
        title, cert = list(certs.items())[-1]
        k_plot = float(args.plot_k) if args.plot_k else float(cert.k_provable)
        from navgame.viz.certificate import plot_certificate  # matplotlib only when a plot is asked for

        plot_certificate(cert, k_plot, args.plot, title=title)
        print(f"wrote {args.plot}")
    if args.json:
        text = json.dumps({t: c.to_dict() for t, c in certs.items()}, indent=2, allow_nan=False)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
    return 0


COMMAND = Command(help="", add_arguments=add_arguments, run=run, simulates=True)
