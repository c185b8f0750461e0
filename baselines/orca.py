"""ORCA (optimal reciprocal collision avoidance, van den Berg et al. 2011) as a navgame robot controller.

The robot is driven by RVO2 through the ``pyrvo`` wheel (``pip install pyrvo``; 2-D only). Each step, in
each world:

==========================  ===================================================================================
RVO2 element                what it is in the navgame world
==========================  ===================================================================================
agent 0 (the robot)         radius ``robot_radius * rho0`` (obstacle radii already fold the robot in, so
                            small), max speed the world's robot cap (``sim.v_robot_max``), preferred velocity
                            that cap towards the target center, current velocity the robot's last velocity
agents 1..m (obstacles)     radius ``rho_j + margin * rho0``, velocity the obstacles' commanded velocity for
                            this step (``sim.state.obstacle_velocity``); what RVO2 computes for them is
                            ignored
a polygon "hole"            the workspace boundary: a regular ``boundary_vertices``-gon inscribed in the
                            sphere of radius ``rho0``, listed clockwise (RVO2's convention for a bounding
                            obstacle the agents stay inside)
==========================  ===================================================================================

The new velocity RVO2 computes for agent 0 is the robot's velocity for the step; the simulator holds it
with clearance-bounded substeps, so ORCA's discrete step can never tunnel through anything.

Limits, stated because they shape the results:

* ORCA is *reciprocal*: against another agent it takes half of the avoidance, assuming the other agent takes
  the other half. navgame's obstacles do not cooperate (an adversary may even chase the robot), so ORCA's
  collision-freedom guarantee does not hold here. The boundary polygon is a static obstacle, for which ORCA
  takes full responsibility.
* The robot aims straight at the target: ORCA is a local method and, like the potential field, can stall
  behind an obstacle that sits on the line to the target.
* A Python loop over worlds (one RVO2 simulator each, kept between steps, about 20 us per world and step).
  This baseline wraps a library; the hot paths of navgame (the kernel laws) have no such loop.

Options (``make_controller("orca:time_horizon=2,margin=0.02")``): see :class:`ORCAController`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.policies.controllers import Controller
from navgame.sim import BatchSim, RobotLaw

__all__ = ["ORCAController", "pyrvo_available"]

FloatArray = NDArray[np.float64]


def _import_pyrvo() -> Any:
    try:
        import pyrvo  # an optional dependency (the orca extra): imported when ORCA is built
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "the ORCA baseline needs the pyrvo wheel (RVO2 bindings): `pip install pyrvo`"
        ) from exc
    return pyrvo


def pyrvo_available() -> bool:
    """Is the ``pyrvo`` package importable?"""
    try:
        _import_pyrvo()
    except ImportError:
        return False
    return True


def _robot_caps(sim: BatchSim) -> FloatArray:
    """Per-world robot speed caps (B,): ``sim.v_robot_max`` where the simulator has them, else the params'."""
    caps = getattr(sim, "v_robot_max", None)
    if caps is None:
        return np.full(sim.batch_size, sim.params.v_robot_max)
    return np.asarray(caps, dtype=np.float64)


@dataclass
class ORCAController(Controller):
    """The robot steered by ORCA (RVO2), towards the target at full speed.

    ==================== ========= ================================================================
    option               default   meaning
    ==================== ========= ================================================================
    ``time_horizon``     1.0       ORCA's horizon against the obstacles (agents), time units
    ``time_horizon_obst`` 0.5      ORCA's horizon against the boundary polygon, time units
    ``robot_radius``     0.005     the robot's radius in RVO2, units of rho0
    ``margin``           0.01      added to each obstacle's radius in RVO2, units of rho0
    ``neighbor_dist``    2.0       how far RVO2 looks for neighbours, units of rho0 (2: everything)
    ``boundary_vertices`` 64       vertices of the polygon inscribed in the workspace boundary
    ==================== ========= ================================================================
    """

    time_horizon: float = 1.0
    time_horizon_obst: float = 0.5
    robot_radius: float = 0.005
    margin: float = 0.01
    neighbor_dist: float = 2.0
    boundary_vertices: int = 64
    _sims: list[Any] = field(default_factory=list, init=False, repr=False)
    _key: tuple[Any, ...] | None = field(default=None, init=False, repr=False)
    law = RobotLaw.EXTERNAL
    name = "orca"

    def __post_init__(self) -> None:
        checks = {
            "time_horizon": self.time_horizon > 0,
            "time_horizon_obst": self.time_horizon_obst > 0,
            "robot_radius": self.robot_radius >= 0,
            "margin": self.margin >= 0,
            "neighbor_dist": self.neighbor_dist > 0,
            "boundary_vertices": int(self.boundary_vertices) >= 8,
        }
        for key, ok in checks.items():
            if not ok:
                raise ValueError(
                    f"orca option {key}={getattr(self, key)!r} is out of range; see ORCAController"
                )
        _import_pyrvo()

    # ------------------------------------------------------------------ set-up
    def _boundary(self, rho0: float) -> list[tuple[float, float]]:
        """The inscribed polygon, clockwise (a bounding obstacle for RVO2)."""
        N = int(self.boundary_vertices)
        ang = -2.0 * math.pi * np.arange(N) / N
        return [(rho0 * math.cos(a), rho0 * math.sin(a)) for a in ang]

    def _build(self, sim: BatchSim) -> None:
        pyrvo = _import_pyrvo()
        p = sim.params
        if p.n != 2:
            raise ValueError(f"the ORCA baseline (RVO2) is 2-D only; this scenario has n={p.n}")
        if p.kinematics != "single":
            raise ValueError("the ORCA baseline gives single-integrator velocities; use kinematics='single'")
        B = sim.batch_size
        r0 = p.rho0
        poly = self._boundary(r0)
        sims = []
        for _ in range(B):
            rvo = pyrvo.RVOSimulator(
                p.dt,
                self.neighbor_dist * r0,
                p.m + 1,
                self.time_horizon,
                self.time_horizon_obst,
                self.robot_radius * r0,
                p.v_robot_max,
            )
            rvo.add_obstacle(poly)
            rvo.process_obstacles()
            rvo.add_agent((0.0, 0.0))  # the robot: agent 0 with the defaults above
            for rj in p.obstacle_radii:
                a = rvo.add_agent(
                    (0.0, 0.0),
                    self.neighbor_dist * r0,
                    p.m + 1,
                    self.time_horizon,
                    self.time_horizon_obst,
                    rj + self.margin * r0,
                    max(p.v_obstacle_max, 1e-9),
                )
                assert a >= 1
            sims.append(rvo)
        self._sims = sims
        self._key = (B, p)

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """Build one RVO2 simulator per world (kept between steps; a restarted world's agents are placed from
        the state at every step, so ``mask`` needs nothing rebuilt)."""
        if mask is None or self._key != (sim.batch_size, sim.params):
            self._build(sim)

    # -------------------------------------------------------------------- step
    def velocity(self, sim: BatchSim) -> FloatArray:
        """ORCA's velocity for the robot in every world, (B, n); zero in finished worlds."""
        s = sim.state
        p = sim.params
        if self._key != (sim.batch_size, p):
            self._build(sim)
        B = sim.batch_size
        out = np.zeros((B, 2))
        vmax = _robot_caps(sim)
        d = s.target - s.robot
        dist = np.linalg.norm(d, axis=-1, keepdims=True)
        pref = vmax[:, None] * d / np.maximum(dist, 1e-300)
        running = np.flatnonzero(s.outcome == 0)
        robot = s.robot.tolist()
        rvel = s.robot_velocity.tolist()
        obst = s.obstacles.tolist()
        ovel = s.obstacle_velocity.tolist()
        prefl = pref.tolist()
        caps = vmax.tolist()
        for b in running:
            rvo = self._sims[b]
            rvo.set_agent_max_speed(0, caps[b])
            rvo.set_agent_position(0, robot[b])
            rvo.set_agent_velocity(0, rvel[b])
            rvo.set_agent_pref_velocity(0, prefl[b])
            for j in range(p.m):
                rvo.set_agent_position(j + 1, obst[b][j])
                rvo.set_agent_velocity(j + 1, ovel[b][j])
                rvo.set_agent_pref_velocity(j + 1, ovel[b][j])
            rvo.do_step()
            v = rvo.get_agent_velocity(0)
            out[b, 0] = v.x
            out[b, 1] = v.y
        return out

    def spec(self) -> str:
        return (
            f"orca:time_horizon={self.time_horizon:g},time_horizon_obst={self.time_horizon_obst:g},"
            f"robot_radius={self.robot_radius:g},margin={self.margin:g},neighbor_dist={self.neighbor_dist:g},"
            f"boundary_vertices={int(self.boundary_vertices)}"
        )
