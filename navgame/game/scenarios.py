"""Named, documented scenarios: ``make(name, **overrides)``.

=================  ==========================================================================================
name               what it is and what it shows
=================  ==========================================================================================
``fig3``           Fig. 3: two obstacles oscillating in antiphase on the horizontal diameter (the gap between
                   them opens and closes), the target circling in the upper half, the robot starting at the
                   bottom: reactive gap timing.
``fig4``           Fig. 4 as the paper describes it: two swarming obstacles (``nu1 = 3, nu2 = 5``: V's
                   minimum at 0.4 rho0) between the robot and a static target, speed ratio 3, k = 10.
``fig5``           Fig. 5: the same at speed ratio 2. The paper reports a block; two obstacles and the plain
                   swarming law do not reproduce one (``docs/calibration.md``).
``swarm4``         Four obstacles (radius 0.12) between robot and target, the swarming law with V's minimum at
                   0.4 rho0, k = 2: the threshold of a small-k robot (``docs/calibration.md``).
``sphero_lab``     Figs. 6-7 (Section 6): rho0 = 150 cm, obstacle radii 20 cm (robot radius folded in),
                   r_T = 25 cm, one static and one circling obstacle, target on a circle, unicycle robot
                   starting near the boundary; figures run it in tracking mode.
``random``         ``m`` obstacles in ``n`` dimensions, a uniformly random valid start per seed.
=================  ==========================================================================================

Speed ratio and horizon (the benchmark's rule): the robot's speed cap is the same at every ratio (``V_ROBOT``
= 0.3 rho0/s in the benchmark scenarios) and the obstacles' cap is ``v_robot_max / speed_ratio``; the horizon
is fixed (1200 steps of 0.05 s: the robot could travel 18 rho0, nine times the longest unobstructed crossing),
so a timeout means *blocked* at every ratio, from 0.25 to 8 and beyond.

Starts: ``swarm4``, ``fig4`` and ``fig5`` sample genuinely different games from a start distribution
(:class:`navgame.game.starts.CorridorStarts`: robot in ``r in [0.55, 0.85] rho0`` at ``-90 +- 40`` degrees,
target in ``r in [0.35, 0.7]`` at ``90 +- 40`` degrees, obstacles uniform in the band 25-75 % of the way from
robot to target within 0.25 rho0 of the segment); ``nominal=True`` gives the paper's nominal start jittered by
``jitter`` instead. ``random`` places everything uniformly; ``fig3`` and ``sphero_lab`` use their nominal
starts (figures).

Overrides: any :class:`navgame.sim.SimParams` field (``horizon=2000``, ``dt=0.02``...), ``speed_ratio``
(sets ``v_obstacle_max = v_robot_max / speed_ratio``), ``k`` (the navigation function's k), and the scenario
fields ``adversary``, ``target_motion``, ``controller``, ``jitter``, ``nominal``, ``m`` and ``n`` (``random``
only). An unknown override is an error.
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
from navgame.sim import DEFAULT_K, BatchSim, SimParams

__all__ = ["Scenario", "make", "names", "resolve"]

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
    controller: str = f"navfn:k={DEFAULT_K:g}"
    robot: tuple[float, ...] | None = None
    obstacles: tuple[tuple[float, ...], ...] | None = None
    target: tuple[float, ...] | None = None
    jitter: float = 0.0
    distribution: CorridorStarts | None = None
    """The start distribution the benchmark samples (``None``: the nominal start, or uniform if none)."""
    nominal: bool = False
    """Use the nominal start (jittered by ``jitter``) even where a ``distribution`` is defined."""
    tracking: bool = False
    """Figures run this scenario in tracking mode (``capture_ends=False``: the robot keeps tracking the
    target after capture); the benchmark and the envs do not."""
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
        return float(opts.get("k", DEFAULT_K)) if name == "navfn" else math.nan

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


V_ROBOT = 0.3
"""The robot's speed cap in every benchmark scenario, rho0 per second: with the 60 s horizon it can travel 18
rho0, nine times the longest unobstructed crossing (2 rho0), at every speed ratio."""

HORIZON = 1200
"""Steps per episode (``dt = 0.05``: 60 s)."""


def _benchmark_params(radii: tuple[float, ...], ratio: float, **kw: Any) -> SimParams:
    base = {
        "rho0": 1.0,
        "target_radius": 0.08,
        "v_robot_max": V_ROBOT,
        "v_target_max": 0.0,
        "horizon": HORIZON,
        "separation": 0.02,
    }
    return SimParams(obstacle_radii=radii, **{**base, **kw}).with_speed_ratio(ratio)


_CORRIDOR = CorridorStarts(
    robot=Region(0.55, 0.85, angle=-90.0, half_width=40.0),
    target=Region(0.35, 0.7, angle=90.0, half_width=40.0),
    along=(0.25, 0.75),
    lateral=0.25,
)
"""The benchmark's start distribution: robot in the lower sector, target in the upper one, obstacles in the
band between them; every draw is a different game, valid by construction."""


def _fig3() -> Scenario:
    # calibrated by studies/calibrate_fig3.py (docs/calibration_fig3.md): the gap closes as the robot
    # arrives, it backs off (twice on the nominal start) and passes between the obstacles when the gap reopens
    return Scenario(
        name="fig3",
        params=_benchmark_params((0.3, 0.3), 3.0, v_target_max=0.05),
        adversary="oscillate:amplitude=0.3,speed=1",
        target_motion="circle:center_x=0,center_y=0.6",
        controller="navfn:k=3",
        robot=(0.0, -0.75),
        obstacles=((-0.5, 0.0), (0.5, 0.0)),
        target=(0.15, 0.6),
        jitter=0.03,
        description="Two obstacles (radius 0.3, centres +-0.5) oscillate in antiphase on the horizontal "
        "diameter (amplitude 0.3 at their speed cap: the gap between them closes for about 5 s of every 19); "
        "the target circles in the upper half; the robot (k = 3) starts at the bottom. Start: the nominal one, "
        "jittered by 0.03 rho0 (docs/calibration_fig3.md).",
        shows="gap timing: the robot backs off from the closing gap, passes when it reopens, reaches the target",
    )


def _swarm_pair(name: str, ratio: float) -> Scenario:
    return Scenario(
        name=name,
        params=_benchmark_params((0.15, 0.15), ratio),
        adversary="swarm:nu1=3,nu2=5",
        target_motion="static",
        controller=f"navfn:k={DEFAULT_K:g}",
        robot=(0.0, -0.75),
        obstacles=((-0.2, -0.1), (0.2, -0.1)),
        target=(0.0, 0.6),
        jitter=0.05,
        distribution=_CORRIDOR,
        description="Two obstacles (radius 0.15) swarm (cohesion/separation potential V) around robot and "
        f"target between them; speed ratio {ratio:g}. Starts: {_CORRIDOR.describe()}; `nominal=True`: the "
        "paper's start jittered by 0.05 rho0.",
        shows="the paper's two-obstacle swarm: the robot outmaneuvers it"
        + ("" if ratio >= 3 else " here too (the paper reports a block at ratio 2; see the calibration)"),
    )


def _swarm4(ratio: float = 2.0) -> Scenario:
    return Scenario(
        name="swarm4",
        params=_benchmark_params((0.12, 0.12, 0.12, 0.12), ratio),
        adversary="swarm:nu1=3,nu2=5",
        target_motion="static",
        controller="navfn:k=2",
        robot=(0.0, -0.75),
        obstacles=((-0.15, -0.35), (0.15, -0.35), (-0.15, 0.05), (0.15, 0.05)),
        target=(0.0, 0.6),
        jitter=0.03,
        distribution=_CORRIDOR,
        description="Four obstacles (radius 0.12) between robot and target, k = 2, swarming with the "
        f"potential's minimum at 0.4 rho0. Starts: {_CORRIDOR.describe()}; `nominal=True`: the calibrated "
        "2x2 cluster on the robot-target line, jittered by 0.03 rho0.",
        shows="the capture-failure threshold of a small-k robot against the swarm",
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
            horizon=HORIZON,
            separation=2.0,
            capture_tol=2.5,
            kinematics="unicycle",
            lookahead=2.0,
            omega_max=8.0,
            report_k=4.0,
        ),
        adversary="circle:n_static=1",
        target_motion="circle",
        controller="navfn:k=4",
        robot=(-100.0, -105.0),
        obstacles=((56.6, 56.6), (-125.0, 0.0)),
        target=(30.0, 0.0),
        jitter=0.01,
        tracking=True,
        description="The Sphero testbed of Section 6: rho0 = 150 cm, obstacle radii 20 cm with the robot's "
        "radius folded in, r_T = 25 cm; obstacle 0 static (top right), obstacle 1 circling; the target "
        "circles; unicycle robot steered by feedback linearization (look-ahead 2 cm), starting near the "
        "boundary (phi about 1). Figures run it in tracking mode (60 s).",
        shows="phi(t) as in Fig. 7: from near 1 to 0 within seconds, then tracking the moving target",
    )


def _random(m: int = 4, n: int = 2) -> Scenario:
    r = 0.12 if n == 2 else 0.15
    return Scenario(
        name="random",
        params=_benchmark_params((r,) * m, 3.0, n=n),
        adversary="random",
        controller=f"navfn:k={DEFAULT_K:g}",
        description=f"{m} obstacles of radius {r} rho0 in {n} dimensions; starts: every sphere and the robot "
        "uniform in the workspace (valid by construction).",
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


def resolve(
    scenario: str | Scenario,
    speed_ratio: float | None = None,
    overrides: dict[str, Any] | None = None,
    *,
    k: float | None = None,
    max_steps: int | None = None,
) -> Scenario:
    """What an environment plays: ``scenario`` (a name for :func:`make`, or a :class:`Scenario`) with
    ``overrides`` and, where given, the speed ratio, the navigation function's ``k`` and the episode length
    ``max_steps`` (the horizon; not both)."""
    ov = dict(overrides or {})
    if max_steps is not None:
        if "horizon" in ov:
            raise TypeError("pass max_steps or horizon, not both (max_steps sets the horizon)")
        if int(max_steps) < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        ov["horizon"] = int(max_steps)
    if speed_ratio is not None:
        ov["speed_ratio"] = float(speed_ratio)
    if k is not None:
        ov["k"] = k
    if isinstance(scenario, Scenario):
        return scenario.with_overrides(**ov) if ov else scenario
    return make(scenario, **ov)
