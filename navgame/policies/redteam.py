"""The red team's scripted strategies, registered: pursuit, target guarding and the trap.

The obstacles are the adversaries; they win an episode when the robot does not capture (timeout or collision).
The strategies live in :mod:`navgame.policies.formations` (feedback formations) and
:mod:`navgame.policies.trap` (model-predictive); this module registers them and the *presets*
(:data:`PRESETS`: a registered name for a strategy with some options set, :class:`navgame.registry.Preset`),
and holds the ratio switch. Every strategy returns velocities in world units and scales by the PER-WORLD cap ``sim.v_obstacle_max`` (or
returns a one-step tracking velocity that the simulator clips to it), so one batch may mix speed ratios.
Lengths in options are in units of ``rho0``. Planar worlds (n = 2). Deterministic (no randomness).

==============  ===========================================================================================
name            behaviour (literature idea)
==============  ===========================================================================================
``intercept``   lead pursuit / proportional-navigation-style interception (Isaacs' pursuit games): every
                obstacle runs at full speed at the robot's position predicted ``lead * t_go`` ahead,
                ``t_go = distance / (v_o + v_r)`` (the head-on closing time); the obstacles converge in front
                of the robot into a crowd whose gaps leave a spurious minimum of phi (k around 10)
``hugguard``    target guarding (Isaacs' "guarding a target"): an arc of obstacles pressed onto the target
                sphere, centred on the robot's predicted bearing and rotating with it; far-side obstacles
                are routed round the target; against large k the robot has to out-orbit the arc
``cupguard``    the same arc with a strongly centre-weighted assignment (the slot on the robot's bearing
                dominates the cost, so it is filled first) and no routing (obstacles dive straight at the target and are
                parked against it): the cup closes early, a spurious minimum for small k
``wideguard``   hugguard's arc wider (ring 0.08 beyond the target, gaps 0.1, lead 0.3): a cup with room
                inside, for intermediate k and two obstacles (fig4); ``guard`` is its old name
``shieldcup``   target guarding at the Apollonius distance: a cup (concave towards the robot) round a virtual
                centre on the target->robot ray, ``alpha * d_T / ratio`` from the target, so it keeps up with
                the robot's line of sight and shrinks onto the target as the robot approaches (k = 10, r <= 3)
``pocket``      a cup round a virtual centre on the robot->target segment at the obstacles' projected centroid
                (alone the robot slides round it; parked by the trap's ``arrive`` it seeds static traps)
``cage``        shieldcup's centre with the obstacles evenly round it (a ring; for m = 4 one obstacle on the
                robot's side closes the mouth): the robot is steered into the ring and held (k = 10 r <= 3,
                k = 1000 r <= 3)
``widecup``     cupguard with wider gaps (0.08): a roomier cup round the target for k = 2 (r = 3-4)
``leadcup``     shieldcup predicting the robot 0.55 s ahead: two obstacles (fig4), k = 10
``switch``      per-world mode switch on the speed ratio (default: cage for r <= 3, intercept above)
``trap``        white-box model-predictive blocking: every few steps each world simulates the robot's known
                law (navfn at its k, full speed) a few seconds ahead for candidate obstacle velocities (the
                held plan, intercept's, cage's, standing still, then each obstacle's heading improved in turn)
                and keeps the plan that delays capture most / leaves the robot farthest from the target: the
                obstacles steer the robot into a spurious minimum of phi (or a dynamic block) and hold it
``snare``       trap for high ratios: a 5 s look-ahead whose plans may park obstacles (headings held for
                part of the horizon, priors driven to their formation and stopped), scored with the
                obstacles frozen for 2 s after the horizon: it prefers static traps (spurious minima the
                obstacles build and hold) to dynamic delays that the fast robot outruns
==============  ===========================================================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary
from navgame.policies.formations import Cage, HugGuard, Interceptor, Pocket, ShieldCup
from navgame.policies.trap import Trap
from navgame.sim import reset_hook

__all__ = ["RatioSwitch", "PRESETS", "STRATEGIES"]


@dataclass
class RatioSwitch(Adversary):
    """Per-world mode switch on the speed ratio ``r = v_robot_max / v_obstacle_max``: worlds with
    ``r <= threshold`` play ``low``, the others ``high`` (both registered adversary specs, e.g.
    ``"shieldcup:alpha=1.2"``; inside a spec string ``:`` is written ``~`` and ``,`` ``/``). Both are
    evaluated on the whole batch.

    ==================  ============  ==========================================================
    parameter           default       meaning
    ==================  ============  ==========================================================
    low                 "cage"        strategy for r <= threshold
    high                "intercept"   strategy for r > threshold
    threshold           3.0           switch ratio
    ==================  ============  ==========================================================
    """

    low: str = "cage"
    high: str = "intercept"
    threshold: float = 3.0
    name = "switch"

    def _advs(self):
        if getattr(self, "_cache", None) is None:

            def build(spec):
                return registry.build("adversary", spec.replace("~", ":").replace("/", ","))

            self._cache = (build(self.low), build(self.high))
        return self._cache

    def reset(self, sim, mask=None):
        for a in self._advs():
            reset_hook(a, sim, mask)

    def act(self, sim):
        lo, hi = self._advs()
        r = sim.v_robot_max / np.maximum(sim.v_obstacle_max, 1e-12)
        vl, vh = lo.act(sim), hi.act(sim)
        return np.where((r <= self.threshold * (1 + 1e-9))[:, None, None], vl, vh)


PRESETS: dict[str, registry.Preset] = {
    p.name: p
    for p in (
        registry.Preset(
            "cupguard",
            HugGuard,
            {"priority": 3.0, "route": False},
            "hugguard for small k: priority 3 (the slot on the robot's bearing first), no routing (obstacles dive "
            "at the target and are parked on it: the cup closes early)",
        ),
        registry.Preset(
            "widecup",
            HugGuard,
            {"priority": 3.0, "route": False, "gap_margin": 0.08},
            "cupguard with wider gaps (0.08): a roomier cup round the target, for k = 2 at ratios 3-4",
        ),
        registry.Preset(
            "wideguard",
            HugGuard,
            {"ring_margin": 0.08, "gap_margin": 0.1, "lead": 0.3},
            "hugguard's arc wider (ring 0.08 beyond the target, gaps 0.1, lead 0.3): a cup with room inside",
        ),
        registry.Preset(
            "guard",
            HugGuard,
            {"ring_margin": 0.08, "gap_margin": 0.1, "lead": 0.3},
            "the old name of wideguard (kept so that configs naming it still run)",
        ),
        registry.Preset(
            "leadcup",
            ShieldCup,
            {"lead": 0.55},
            "shieldcup predicting the robot 0.55 s ahead: two obstacles (fig4), k = 10",
        ),
        registry.Preset(
            "snare",
            Trap,
            {
                "horizon": 5.0,
                "settle": 2.0,
                "stops": "1+0.5+0.25",
                "arrive": True,
                "priors": "intercept+cage+pocket+cupguard",
            },
            "trap for high ratios: a 5 s look-ahead whose plans may park obstacles, scored with them frozen 2 s "
            "after it (static traps over dynamic delays)",
        ),
    )
}
"""Registered option sets of the strategies (``navgame list adversaries`` shows them with their options).

``snare`` (:class:`~navgame.policies.trap.Trap` for high speed ratios): at ratio >= 4 the robot is past the
obstacles in a few seconds unless it comes to rest in a spurious minimum of phi, where its speed no longer
matters. Every heading of the coordinate ascent is also tried for only part of the horizon and then standing
still (``stops``: a formation the obstacles reach and hold), every prior also as "full speed to its one-step
target, then stop" (``arrive``: the pocket, cage and cup formations parked), and after the horizon the
obstacles freeze while the robot runs on ``settle`` s, so a plan scores as a block only if the robot stays
blocked once the obstacles stop. The horizon is 5 s (the robot's whole unobstructed approach, about
1.2 rho0 at 0.3 rho0/s). It costs about 3x the trap per world-step."""

STRATEGIES: dict[str, Any] = {
    "intercept": Interceptor,
    "hugguard": HugGuard,
    "pocket": Pocket,
    "shieldcup": ShieldCup,
    "cage": Cage,
    "switch": RatioSwitch,
    "trap": Trap,
    **PRESETS,
}
"""Every registered name of this module and what it builds (a class or a :class:`~navgame.registry.Preset`)."""

for _name, _target in STRATEGIES.items():
    registry.register("adversary", _name, _target, source="navgame")
