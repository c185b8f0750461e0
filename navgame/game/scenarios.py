"""Named, documented scenarios: ``make(name, **overrides)``.

=================  ==========================================================================================
name               what it is and what it shows
=================  ==========================================================================================
``fig3``           Fig. 3: two obstacles oscillating in antiphase on the horizontal diameter (the gap between
                   them opens and closes), the target circling in the upper half, the robot starting at the
                   bottom. Shows reactive gap-timing; the robot captures.
``fig4``           Fig. 4 as the paper describes it: two swarming obstacles (``nu1 = 3, nu2 = 5``: V's
                   minimum at 0.4 rho0) between the robot and a static target, speed ratio 3, k = 10. The
                   robot gets through (128/128 episodes).
``fig5``           Fig. 5: the same at speed ratio 2. The paper reports a block; two obstacles and the plain
                   swarming law do not reproduce one: none of 4,536 two-obstacle settings blocked at ratio 2
                   and let the robot through at ratio 3 (``docs/calibration.md``). Here the robot gets
                   through too, later (128/128, median 127 steps against 85 at ratio 3).
``swarm4``         The calibrated variant that shows the threshold: four swarming obstacles (radius 0.12)
                   in a 2x2 cluster on the robot-target line, V's minimum at 0.4 rho0, k = 2. Blocked at
                   ratio 2 (0/128 captures, still at 4x the horizon), through at ratio 3 (128/128); the
                   50 % crossing lies between 2 and 2.25; the block needs k <= 2 (``docs/calibration.md``).
``sphero_lab``     Fig. 6 (Section 6): rho0 = 150 cm, obstacle radii 20 cm (robot radius folded in), r_T = 25
                   cm, one static and one circling obstacle, target on a circle, unicycle robot.
``random``         ``m`` obstacles in ``n`` dimensions, a random valid start per seed.
=================  ==========================================================================================

Overrides: any :class:`navgame.sim.batch.SimParams` field (``horizon=2000``, ``dt=0.02``...), ``speed_ratio``
(sets ``v_robot_max = speed_ratio * v_obstacle_max``), ``k`` (the navigation function's k), and the scenario
fields ``adversary``, ``target_motion``, ``controller``, ``jitter``, ``m`` and ``n`` (``random`` only).
An unknown override is an error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame import registry
from navgame.core import rng
from navgame.core.world import SphereWorld
from navgame.game.starts import CorridorStarts, Region, random_valid_start
from navgame.policies import make_controller, make_target_motion
from navgame.sim import BatchSim, SimParams

__all__ = ["Scenario", "make", "names"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Scenario:
    """A scenario: simulator parameters, start, target motion, default adversary and controller.

    ``robot``, ``obstacles``, ``target`` give the nominal start (``None``: random valid start per seed);
    each seed perturbs every position by up to ``jitter`` (units of rho0), keeping the world valid.
    """

    name: str
    params: SimParams
    adversary: str = "static"
    target_motion: str = "static"
    controller: str = "navfn:k=10"
    robot: tuple[float, ...] | None = None
    obstacles: tuple[tuple[float, ...], ...] | None = None
    target: tuple[float, ...] | None = None
    jitter: float = 0.0
    distribution: CorridorStarts | None = None
    """The start distribution the benchmark samples (``None``: the nominal start, or uniform if none)."""
    nominal: bool = False
    """Use the nominal start (jittered by ``jitter``) even where a ``distribution`` is defined."""
    description: str = ""
    shows: str = ""

    @property
    def speed_ratio(self) -> float:
        """``v_robot_max / v_obstacle_max``."""
        return self.params.speed_ratio

    @property
    def k(self) -> float:
        """The navigation function's k in the default controller (``nan`` if it is not ``navfn``)."""
        name, _args, opts = registry.parse_spec(self.controller)
        return float(opts.get("k", 10.0)) if name == "navfn" else math.nan

    def sample_start(self, seeds: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Robot (B, n), obstacles (B, m, n), target (B, n) for each seed; valid, batch-independent."""
        p = self.params
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        if self.distribution is not None and not self.nominal:
            return self.distribution.sample(p, seeds)
        if self.robot is None:
            return random_valid_start(p, seeds)
        B = seeds.shape[0]
        r0 = np.broadcast_to(np.asarray(self.robot, np.float64), (B, p.n)).copy()
        o0 = np.broadcast_to(np.asarray(self.obstacles, np.float64).reshape(p.m, p.n), (B, p.m, p.n)).copy()
        t0 = np.broadcast_to(np.asarray(self.target, np.float64), (B, p.n)).copy()
        if self.jitter <= 0:
            return r0, o0, t0
        orad = np.asarray(p.obstacle_radii)
        robot, obst, targ = r0.copy(), o0.copy(), t0.copy()
        todo = np.ones(B, bool)
        for rnd in range(64):
            j = self.jitter * p.rho0 * (2 * rng.uniform(seeds, 500 + rnd, (p.m + 2, p.n)) - 1)
            rr, oo, tt = r0 + j[:, 0], o0 + j[:, 1 : 1 + p.m], t0 + j[:, -1]
            w = SphereWorld(p.rho0, oo, orad, tt, p.target_radius, p.separation, validate=False)
            ok = w.is_valid() & w.contains(rr)
            if p.m:
                clr = np.linalg.norm(rr[:, None] - oo, axis=-1) - orad
                ok &= clr.min(axis=-1) > 2 * p.separation
            ok &= np.linalg.norm(rr - tt, axis=-1) > p.target_radius + 2 * p.separation
            got = ok & todo
            robot[got], obst[got], targ[got] = rr[got], oo[got], tt[got]
            todo &= ~got
            if not todo.any():
                break
        return robot, obst, targ  # worlds never jittered validly keep the nominal start

    def make_sim(self, controller: Any = None) -> BatchSim:
        """A :class:`BatchSim` with this scenario's controller (or ``controller``) and target motion."""
        return BatchSim(
            self.params,
            make_controller(controller if controller is not None else self.controller),
            make_target_motion(self.target_motion),
        )

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with overrides applied (see the module docstring); unknown names are an error."""
        params_names = {f.name for f in dataclasses.fields(SimParams)}
        scen_names = {"adversary", "target_motion", "controller", "jitter", "nominal"}
        pchanges: dict[str, Any] = {}
        schanges: dict[str, Any] = {}
        ratio = overrides.pop("speed_ratio", None)
        k = overrides.pop("k", None)
        for key, val in overrides.items():
            if key in params_names:
                pchanges[key] = val
            elif key in scen_names:
                schanges[key] = val
            else:
                raise TypeError(
                    f"unknown override {key!r} for scenario {self.name!r}; use a SimParams field "
                    f"({', '.join(sorted(params_names))}), speed_ratio, k, or one of {sorted(scen_names)}"
                )
        params = self.params.replace(**pchanges) if pchanges else self.params
        if ratio is not None:
            params = params.with_speed_ratio(float(ratio))
        out = dataclasses.replace(self, params=params, **schanges)
        if k is not None:
            name, _args, opts = registry.parse_spec(out.controller)
            if name != "navfn":
                raise ValueError(f"k applies to the navfn controller, not {out.controller!r}")
            opts["k"] = float(k)
            out = dataclasses.replace(
                out, controller="navfn:" + ",".join(f"{a}={b}" for a, b in opts.items())
            )
        return out


def _fig3() -> Scenario:
    return Scenario(
        name="fig3",
        params=SimParams(
            rho0=1.0,
            obstacle_radii=(0.2, 0.2),
            target_radius=0.08,
            v_robot_max=0.3,
            v_obstacle_max=0.1,
            v_target_max=0.05,
            horizon=1200,
            separation=0.02,
        ),  # fmt: skip
        adversary="oscillate:amplitude=0.2",
        target_motion="circle:center_x=0,center_y=0.6",
        controller="navfn:k=10",
        robot=(0.0, -0.8),
        obstacles=((-0.45, 0.0), (0.45, 0.0)),
        target=(0.15, 0.6),
        jitter=0.03,
        description="Two obstacles oscillate in antiphase on the horizontal diameter; the target circles in "
        "the upper half; the robot starts at the bottom.",
        shows="gap timing: the robot waits for the gap, passes, and reaches the moving target",
    )


def _swarm_pair(name: str, ratio: float) -> Scenario:
    return Scenario(
        name=name,
        params=SimParams(
            rho0=1.0,
            obstacle_radii=(0.15, 0.15),
            target_radius=0.08,
            v_obstacle_max=0.1,
            v_robot_max=0.1 * ratio,
            v_target_max=0.0,
            horizon=1200,
            separation=0.02,
        ),  # fmt: skip
        adversary="swarm:nu1=3,nu2=5",
        target_motion="static",
        controller="navfn:k=10",
        robot=(0.0, -0.75),
        obstacles=((-0.2, -0.1), (0.2, -0.1)),
        target=(0.0, 0.6),
        jitter=0.05,
        description="Two obstacles swarm (cohesion/separation potential V) around robot and target between "
        f"them; speed ratio {ratio:g}.",
        shows="the paper's two-obstacle swarm: the robot outmaneuvers it"
        + ("" if ratio >= 3 else " here too (the paper reports a block at ratio 2; see the calibration)"),
    )


def _swarm4(ratio: float = 2.0) -> Scenario:
    return Scenario(
        name="swarm4",
        params=SimParams(
            rho0=1.0,
            obstacle_radii=(0.12, 0.12, 0.12, 0.12),
            target_radius=0.08,
            v_obstacle_max=0.1,
            v_robot_max=0.1 * ratio,
            v_target_max=0.0,
            horizon=1200,
            separation=0.02,
        ),  # fmt: skip
        adversary="swarm:nu1=3,nu2=5",
        target_motion="static",
        controller="navfn:k=2",
        robot=(0.0, -0.75),
        obstacles=((-0.15, -0.35), (0.15, -0.35), (-0.15, 0.05), (0.15, 0.05)),
        target=(0.0, 0.6),
        jitter=0.03,
        description="Four swarming obstacles clustered on the robot-target line, k = 2, the potential's "
        "minimum at 0.4 rho0.",
        shows="the capture-failure threshold: blocked at ratio 2, through at ratio 3",
    )


def _sphero_lab() -> Scenario:
    return Scenario(
        name="sphero_lab",
        params=SimParams(
            rho0=150.0,
            obstacle_radii=(20.0, 20.0),
            target_radius=25.0,
            v_robot_max=30.0,
            v_obstacle_max=10.0,
            v_target_max=10.0,
            horizon=1200,
            separation=2.0,
            capture_tol=2.5,
            kinematics="unicycle",
            lookahead=2.0,
            omega_max=8.0,
            report_k=4.0,
        ),  # fmt: skip
        adversary="circle:n_static=1",
        target_motion="circle",
        controller="navfn:k=4",
        robot=(60.0, -75.0),
        obstacles=((56.6, 56.6), (-125.0, 0.0)),
        target=(30.0, 0.0),
        jitter=0.01,
        description="The Sphero testbed of Section 6: rho0 = 150 cm, obstacle radii 20 cm with the robot's "
        "radius folded in, r_T = 25 cm; obstacle 0 static (top right), obstacle 1 circling; the target "
        "circles; unicycle robot steered by feedback linearization (look-ahead 2 cm).",
        shows="phi(t) as in Fig. 7: from near 1 to 0 within seconds, then tracking the moving target",
    )


def _random(m: int = 4, n: int = 2) -> Scenario:
    r = 0.12 if n == 2 else 0.15
    return Scenario(
        name="random",
        params=SimParams(
            rho0=1.0,
            obstacle_radii=(r,) * m,
            target_radius=0.08,
            n=n,
            v_obstacle_max=0.1,
            v_robot_max=0.3,
            v_target_max=0.0,
            horizon=1200,
            separation=0.02,
        ),  # fmt: skip
        adversary="random",
        controller="navfn:k=10",
        description=f"{m} obstacles of radius {r} rho0 in {n} dimensions, a random valid start per seed.",
        shows="generalization over starts",
    )


def _fig4() -> Scenario:
    """Fig. 4: two swarming obstacles between robot and target, speed ratio 3."""
    return _swarm_pair("fig4", 3.0)


def _fig5() -> Scenario:
    """Fig. 5: the same at speed ratio 2."""
    return _swarm_pair("fig5", 2.0)


for _name, _factory, _doc in (
    ("fig3", _fig3, "Fig. 3: two obstacles oscillating in antiphase, target circling, robot at the bottom"),
    ("fig4", _fig4, "Fig. 4: two swarming obstacles between robot and target, speed ratio 3"),
    ("fig5", _fig5, "Fig. 5: the same at speed ratio 2"),
    ("swarm4", _swarm4, "four swarming obstacles clustered on the robot-target line, k = 2: the threshold"),
    ("sphero_lab", _sphero_lab, "Figs. 6-7: the Sphero testbed in cm, unicycle robot, circling target"),
    ("random", _random, "m obstacles in n dimensions (options m, n), a random valid start per seed"),
):
    registry.register("scenario", _name, _factory, doc=_doc, source="navgame")


def names() -> list[str]:
    """The registered scenario names."""
    return registry.names("scenario")


def make(name: str, **overrides: Any) -> Scenario:
    """Scenario ``name`` (a registered name, ``"random:m=6"``, or ``"package.module:factory"``) with
    ``overrides`` (see the module docstring). Options the scenario's factory takes (``m``, ``n`` for
    ``random``) may be given either way."""
    base_name, args, opts = registry.parse_spec(name)
    factory = registry.resolve("scenario", base_name)
    takes = {o[0] for o in registry.options_of(factory)}
    for key in list(overrides):
        if key in takes:
            opts[key] = overrides.pop(key)
    try:
        base = factory(*args, **opts)
    except TypeError as exc:
        raise registry.RegistryError(f"bad scenario {name!r}: {exc}") from exc
    if not isinstance(base, Scenario):
        raise registry.RegistryError(
            f"scenario factory {base_name!r} returned {type(base).__name__}, not a Scenario"
        )
    return base.with_overrides(**overrides) if overrides else base
