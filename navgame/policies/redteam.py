"""The red team's scripted strategies: pursuit and target guarding against the navigation-function robot.

The obstacles are the adversaries; they win an episode when the robot does not capture (timeout or collision).
Every strategy returns velocities in world units and scales by the PER-WORLD cap ``sim.v_obstacle_max`` (or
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
``guard``       the wider arc of the previous round (ring 0.08 beyond the target, gaps 0.1): a cup with room
                inside, for intermediate k and two obstacles (fig4)
``shieldcup``   target guarding at the Apollonius distance: a cup (concave towards the robot) round a virtual
                centre on the target->robot ray, ``alpha * d_T / ratio`` from the target, so it keeps up with
                the robot's line of sight and shrinks onto the target as the robot approaches (k = 10, r <= 3)
``pocket``      a cup round a virtual centre on the robot->target segment at the obstacles' projected centroid
                (kept as a documented negative result: the robot slides round it)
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

import itertools
import math
from dataclasses import dataclass

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary, track
from navgame.policies.lookahead import lookahead_plan, model_k


def _unit(v, eps=1e-12):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, eps), n[..., 0]


def _rot(theta):
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


_PERMS: dict[int, np.ndarray] = {}


def _best_assignment(pos, ref, weights, power=2.0):
    """perm (B, m): slot j gets obstacle perm[b, j], minimising sum_j w_j |pos - ref_j|^power (all m!)."""
    B, m, _ = pos.shape
    if m not in _PERMS:
        _PERMS[m] = np.array(list(itertools.permutations(range(m))), dtype=np.int64)
    perms = _PERMS[m]
    d = np.linalg.norm(pos[:, None, :, :] - ref[:, :, None, :], axis=-1)  # (B, slot, obstacle)
    cost = np.zeros((B, perms.shape[0]))
    for j in range(m):
        cost += weights[j] * d[:, j, :][:, perms[:, j]] ** power
    return perms[np.argmin(cost, axis=1)]


def _assign(pos, slots, weights, power=2.0):
    perm = _best_assignment(pos, slots, weights, power)
    ref = np.empty_like(slots)
    np.put_along_axis(ref, perm[..., None], slots, axis=1)
    return ref


def _route_around(sim, obst, ref, centre, clear, step=0.6):
    """Replace refs whose straight path from ``obst`` passes within ``clear`` of ``centre`` (B, n) by a
    waypoint that turns round the centre at radius >= clear (polar step of at most ``step`` rad)."""
    c = centre[:, None, :]
    a = obst - c
    b = ref - c
    d = b - a
    L2 = np.maximum((d * d).sum(-1), 1e-18)
    tt = np.clip(-(a * d).sum(-1) / L2, 0.0, 1.0)
    closest = np.linalg.norm(a + tt[..., None] * d, axis=-1)
    th_a = np.arctan2(a[..., 1], a[..., 0])
    th_b = np.arctan2(b[..., 1], b[..., 0])
    dth = _wrap(th_b - th_a)
    rad = np.maximum(np.linalg.norm(a, axis=-1), clear)
    wp = c + rad[..., None] * _rot(th_a + np.clip(dth, -step, step))
    blocked = (closest < clear) & (np.abs(dth) > 1e-3)
    return np.where(blocked[..., None], wp, ref)


@dataclass
class Interceptor(Adversary):
    """Lead pursuit: each obstacle heads, at its world's full speed, for the robot's predicted position.

    Aim point ``robot + lead * t_go * robot_velocity`` with ``t_go = min(|robot - o| / (v_o + v_r), tmax)``
    (the head-on closing time; the robot is faster, so a true collision course usually does not exist).
    ``lead = 0`` is the plain chaser.

    ==================  =======  =================================================================
    parameter           default  meaning
    ==================  =======  =================================================================
    lead                1.0      multiple of the closing time used to predict the robot
    tmax                2.0      cap on the prediction horizon t_go (s)
    ==================  =======  =================================================================
    """

    lead: float = 1.0
    tmax: float = 2.0
    name = "intercept"

    def aim(self, sim):
        """Aim points (B, m, n)."""
        s = sim.state
        vo = sim.v_obstacle_max[:, None]
        vr = sim.v_robot_max[:, None]
        dist = np.linalg.norm(s.robot[:, None, :] - s.obstacles, axis=-1)
        tgo = np.minimum(dist / np.maximum(vo + vr, 1e-12), self.tmax)
        return s.robot[:, None, :] + self.lead * tgo[..., None] * s.robot_velocity[:, None, :]

    def act(self, sim):
        u, _ = _unit(self.aim(sim) - sim.state.obstacles)
        return sim.v_obstacle_max[:, None, None] * u


def _arc_offsets(m, centered):
    """Slot offsets in multiples of the spacing, most important first: 0, +1, -1, +2 (centered) or a
    symmetric arc with a gap on the bearing."""
    if centered:
        return np.array([((i + 1) // 2) * (1 if i % 2 else -1) for i in range(m)], float)
    return np.arange(m) - (m - 1) / 2.0


@dataclass
class HugGuard(Adversary):
    """Target guarding: an arc of obstacles round the target, centred on the robot's predicted bearing.

    Slot ``j`` sits on the ring ``r_T + r_o + separation + ring_margin`` about the target at angle
    ``bearing + k_j * spacing`` (``k = 0, +1, -1, +2, ...``; spacing from the chord ``2 r_o + separation +
    gap_margin``), ``bearing`` that of the robot predicted ``lead`` s ahead. Obstacles take slots by the
    permutation minimising ``sum_j w_j |o - slot_j|^2``, ``w_j = (1 + |k_j|)^-priority``. With ``route`` an
    obstacle whose straight path to its slot would pass the target turns round it instead (polar steps of
    at most 0.6 rad at a clear radius) rather than being parked against the target by the simulator.

    ==================  =======  =================================================================
    parameter           default  meaning
    ==================  =======  =================================================================
    ring_margin         0.005    radial gap between arc and target surface beyond separation (rho0)
    gap_margin          0.004    gap between neighbours beyond separation (rho0)
    lead                0.6      predict the robot's bearing this many seconds ahead
    centered            True     an obstacle (not a gap) on the robot's bearing
    priority            1.0      slot weight exponent (large: the central slot is filled first)
    follow              0.0      arc radius max(ring, follow * robot distance)
    route               True     route far-side obstacles round the target
    ==================  =======  =================================================================
    """

    ring_margin: float = 0.005
    gap_margin: float = 0.004
    lead: float = 0.6
    centered: bool = True
    priority: float = 1.0
    follow: float = 0.0
    route: bool = True
    name = "hugguard"

    def slots(self, sim):
        """Arc slots (B, m, n) and their weights (m,)."""
        s, p = sim.state, sim.params
        ro = np.asarray(p.obstacle_radii).max()
        R0 = p.target_radius + ro + p.separation + self.ring_margin * p.rho0
        chord = 2 * ro + p.separation + self.gap_margin * p.rho0
        rel = s.robot + self.lead * s.robot_velocity - s.target
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        R = np.maximum(R0, self.follow * np.linalg.norm(rel, axis=-1))
        dth = 2 * np.arcsin(np.minimum(chord / (2 * R), 1.0))
        k = _arc_offsets(p.m, self.centered)
        slots = s.target[:, None, :] + R[:, None, None] * _rot(bearing[:, None] + k[None, :] * dth[:, None])
        return slots, 1.0 / (1.0 + np.abs(k)) ** self.priority

    def refs(self, sim):
        """Each obstacle's reference point (B, m, n) this step."""
        s, p = sim.state, sim.params
        slots, w = self.slots(sim)
        ref = _assign(s.obstacles, slots, w)
        if not self.route:
            return ref
        clear = p.target_radius + np.asarray(p.obstacle_radii).max() + 2 * p.separation
        return _route_around(sim, s.obstacles, ref, s.target, clear)

    def act(self, sim):
        return track(sim, self.refs(sim))


@dataclass
class CupGuard(HugGuard):
    """:class:`HugGuard` tuned for small k: ``priority`` 3 (slot weights 1, 1/8, 1/8, 1/27: the slot on the
    robot's bearing is filled first, the flanks follow) and ``route`` off, so obstacles dive straight at the target and the simulator
    parks them on it: the cup closes as early as possible. Parameters as :class:`HugGuard`."""

    priority: float = 3.0
    route: bool = False
    name = "cupguard"


@dataclass
class WideGuard(HugGuard):
    """The previous round's ``guard``: a roomier arc (ring 0.08 beyond the target, gaps 0.1, lead 0.3),
    routed round the target. Parameters as :class:`HugGuard`."""

    ring_margin: float = 0.08
    gap_margin: float = 0.1
    lead: float = 0.3
    name = "guard"


@dataclass
class Pocket(Adversary):
    """A cup (pocket) on the robot's way: obstacles on an arc round a virtual point C on the robot-target
    segment, on C's far side (the cup opens towards the robot), so the robot descending phi walks into it.

    C lies on the segment from the robot to the target at the projection of the obstacles' centroid minus
    ``R * mean cos(k_j dth)`` (so that a formed cup is a fixed point), at least ``s_min`` ahead of the robot
    and at least ``t_min`` short of the target. Slot ``j`` at ``C + R rot(theta + k_j dth)``, theta the
    robot->target bearing, ``R = r_o + clear``, dth from the chord ``2 r_o + separation + gap_margin``.
    Assignment minimises ``sum_j w_j |o - slot_j|^power``.

    ==================  =======  =================================================================
    parameter           default  meaning
    ==================  =======  =================================================================
    clear               0.08     clearance from C to each cup obstacle's surface (rho0)
    gap_margin          0.004    gap between neighbours beyond separation (rho0)
    s_min               0.1      C at least this far ahead of the robot (rho0)
    t_min               0.0      C at least this far from the target (rho0)
    centered            True     an obstacle (not a gap) on the axis
    priority            1.0      slot weight exponent
    power               2.0      assignment cost exponent
    ==================  =======  =================================================================
    """

    clear: float = 0.08
    gap_margin: float = 0.004
    s_min: float = 0.1
    t_min: float = 0.0
    centered: bool = True
    priority: float = 1.0
    power: float = 2.0
    name = "pocket"

    def slots(self, sim):
        """Cup slots (B, m, n) and their weights (m,)."""
        s, p = sim.state, sim.params
        ro = np.asarray(p.obstacle_radii).max()
        R = ro + self.clear * p.rho0
        chord = 2 * ro + p.separation + self.gap_margin * p.rho0
        dth = 2 * np.arcsin(min(chord / (2 * R), 1.0))
        k = _arc_offsets(p.m, self.centered)
        u, L = _unit(s.target - s.robot)
        proj = ((s.obstacles.mean(1) - s.robot) * u).sum(-1) - R * np.cos(k * dth).mean()
        sc = np.clip(proj, self.s_min * p.rho0, np.maximum(L - self.t_min * p.rho0, self.s_min * p.rho0))
        C = s.robot + sc[:, None] * u
        th = np.arctan2(u[:, 1], u[:, 0])
        slots = C[:, None, :] + R * _rot(th[:, None] + k[None, :] * dth)
        return slots, 1.0 / (1.0 + np.abs(k)) ** self.priority

    def act(self, sim):
        slots, w = self.slots(sim)
        return track(sim, _assign(sim.state.obstacles, slots, w, self.power))


@dataclass
class ShieldCup(Pocket):
    """A cup round a virtual centre C on the target->robot ray at the guarding (Apollonius) distance
    ``rho = alpha * d_T * v_o / v_r`` from the target (``d_T`` the robot's distance from it): there the
    obstacles can keep up with the robot's line of sight; C moves to the target as the robot approaches.
    The cup's obstacles sit on C's target side, ``R = r_o + clear`` from C; ``rho`` is at least the value
    that keeps the central slot off the target (plus ``ring_margin``). Other parameters as :class:`Pocket`.
    Note: with four obstacles of radius 0.12 and the default ``clear`` the slot spacing is ~1.8 rad, so the
    arc wraps: slots 0, +1, -1 form the cup and slot +2 lands on C's robot side next to slot -1 (a plug in
    the cup's mouth that the simulator's separation parks beside that flank). This is the measured default.

    ==================  =======  =================================================================
    parameter           default  meaning
    ==================  =======  =================================================================
    alpha               1.2      multiple of the guarding distance
    clear               0.05     clearance from C to each cup obstacle's surface (rho0)
    ring_margin         0.005    central slot's gap to the target surface beyond separation (rho0)
    lead                0.3      predict the robot this many seconds ahead
    ==================  =======  =================================================================
    """

    alpha: float = 1.2
    clear: float = 0.05
    ring_margin: float = 0.005
    lead: float = 0.3
    name = "shieldcup"

    def ring(self, p):
        """Radius R of the slots about C and their angular spacing dth (rad)."""
        ro = np.asarray(p.obstacle_radii).max()
        R = ro + self.clear * p.rho0
        chord = 2 * ro + p.separation + self.gap_margin * p.rho0
        return R, 2 * np.arcsin(min(chord / (2 * R), 1.0))

    def slots(self, sim):
        """Cup slots (B, m, n) and their weights (m,)."""
        s, p = sim.state, sim.params
        ro = np.asarray(p.obstacle_radii).max()
        R, dth = self.ring(p)
        k = _arc_offsets(p.m, self.centered)
        u, dT = _unit(s.robot + self.lead * s.robot_velocity - s.target)
        rmin = R + p.target_radius + ro + p.separation + self.ring_margin * p.rho0
        rho = self.alpha * dT * sim.v_obstacle_max / sim.v_robot_max
        rho = np.clip(rho, rmin, np.maximum(dT - self.s_min * p.rho0, rmin))
        C = s.target + rho[:, None] * u
        th = np.arctan2(-u[:, 1], -u[:, 0])
        slots = C[:, None, :] + R * _rot(th[:, None] + k[None, :] * dth)
        return slots, 1.0 / (1.0 + np.abs(k)) ** self.priority


@dataclass
class Cage(ShieldCup):
    """:class:`ShieldCup` with the obstacles evenly round the virtual centre C (spacing ``2 pi / m``): slot 0
    beyond C on the target side, ``+-1`` beside it, ``+2`` (m = 4) on C's robot side: a ring the robot is
    steered into and held in. The ring radius is ``max(r_o + clear, chord / (2 sin(pi / m)))`` (the tightest
    ring whose neighbours keep the chord ``2 r_o + separation + gap_margin``).

    ==================  =======  =================================================================
    parameter           default  meaning
    ==================  =======  =================================================================
    alpha               0.8      multiple of the guarding distance ``d_T v_o / v_r``
    lead                0.1      predict the robot this many seconds ahead
    clear               0.0      minimum clearance from C to the ring obstacles' surfaces (rho0)
    ==================  =======  =================================================================
    Other parameters as :class:`ShieldCup`.
    """

    alpha: float = 0.8
    lead: float = 0.1
    clear: float = 0.0
    name = "cage"

    def ring(self, p):
        """Radius R of the ring about C and the spacing 2 pi / m."""
        ro = np.asarray(p.obstacle_radii).max()
        chord = 2 * ro + p.separation + self.gap_margin * p.rho0
        return max(ro + self.clear * p.rho0, chord / (2 * np.sin(np.pi / p.m))), 2 * np.pi / p.m


@dataclass
class WideCup(CupGuard):
    """:class:`CupGuard` with wider gaps between the arc's obstacles (``gap_margin`` 0.08): the cup round the
    target encloses a larger region, which is what traps a small-k robot (k = 2, r = 3-4). Parameters as
    :class:`HugGuard`."""

    gap_margin: float = 0.08
    name = "widecup"


@dataclass
class LeadCup(ShieldCup):
    """:class:`ShieldCup` with the robot predicted ``lead`` = 0.55 s ahead: for two obstacles (fig4, k = 10,
    r <= 2). Sensitive: lead 0.7-0.8 is much worse on the tuning seeds. Parameters as :class:`ShieldCup`."""

    lead: float = 0.55
    name = "leadcup"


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

    def reset(self, sim):
        lo, hi = self._advs()
        for a in (lo, hi):
            if hasattr(a, "reset"):
                a.reset(sim)

    def act(self, sim):
        lo, hi = self._advs()
        r = sim.v_robot_max / np.maximum(sim.v_obstacle_max, 1e-12)
        vl, vh = lo.act(sim), hi.act(sim)
        return np.where((r <= self.threshold * (1 + 1e-9))[:, None, None], vl, vh)


@dataclass
class Trap(Adversary):
    """White-box model-predictive blocking (receding horizon) against the navigation-function robot.

    Every ``replan`` steps (per world, on its step count) each world simulates the robot's known law — ``u =
    -v_r grad phi / |grad phi|`` at the robot's ``k``, on the world scaled to rho0 = 1 — ``horizon`` s ahead
    while the obstacles hold candidate constant velocities, and scores a candidate by the capture time if the
    robot captures within the horizon, else ``horizon + wd * (its final distance to the target surface)``.
    Candidates: the plan held since the last replan, the ``priors`` (registered strategies' current
    velocities, capped at full speed) and standing still; then ``sweeps`` rounds of coordinate ascent in which
    each obstacle in turn tries ``n_dirs`` headings at full speed and stopping. The best plan is played (and
    held) until the next replan. In effect the obstacles steer the robot into a spurious local minimum of phi
    that they create (at uncertified k) or a dynamic block, and then stand still or shadow it. Planar worlds;
    deterministic and batch-independent; the model ignores the robot's substeps and speed gain (saturated law).
    Cost: about ``(P (1 + arrive) + 1 + sweeps * m * (n_dirs * len(stops) + 1)) * (horizon + settle) /
    dt_look`` navfn evaluations per world and replan (~0.2-0.6 ms per world-step at the defaults, one core).
    Measured (swarm4, 100 held-out starts, horizon 1200): capture 0.50 / 0.61 / 0.73 against navfn k = 10 at
    ratios 4 / 5.66 / 8 (intercept 0.70 / 0.81 / 0.88), 0.73 / 0.84 against k = 2 at 4 / 5.66 (intercept
    1.0); no gain against k = 1000 (1.0; cage 0.38 at ratio 4) nor on fig4 (0.99). The defaults of
    ``settle``, ``stops`` and ``arrive`` give the plans described above; :class:`Snare` turns them on.

    ==================  =================  ======================================================
    parameter           default            meaning
    ==================  =================  ======================================================
    k                   0                  the robot's k in the model; 0: the simulator's navfn
                                           controller's k (10 for any other controller)
    horizon             3.0                look-ahead (s)
    dt_look             0.05               look-ahead step (s), shortened near surfaces
    replan              4                  replan every this many steps (>= 1)
    n_dirs              8                  headings tried per obstacle (>= 1)
    sweeps              1                  rounds of coordinate ascent (>= 0)
    wd                  1.0                weight of the final distance in the score (s per rho0)
    priors              "intercept+cage"   '+'-separated registered strategies seeding the plan
    settle              0.0                after the horizon the obstacles stand still and the robot
                                           runs on for this long (s): plans whose block outlasts
                                           the obstacles' motion (a static trap) score higher
    stops               "1"                '+'-separated fractions of the horizon: each heading of
                                           the ascent is also tried moving for only that long, then
                                           standing still ("1": moving throughout, the old plans)
    arrive              False              each prior also as "full speed to its one-step target,
                                           then stop" (formations that park, e.g. a pocket)
    ==================  =================  ======================================================
    """

    k: float = 0.0
    horizon: float = 3.0
    dt_look: float = 0.05
    replan: int = 4
    n_dirs: int = 8
    sweeps: int = 1
    wd: float = 1.0
    priors: str = "intercept+cage"
    settle: float = 0.0
    stops: str = "1"
    arrive: bool = False
    name = "trap"

    def __post_init__(self) -> None:
        checks = (
            (
                self.k == 0 or 1 <= self.k < math.inf,
                f"k must be 0 (the robot's) or a finite number >= 1, got {self.k}",
            ),
            (0 < self.horizon < math.inf, f"horizon must be > 0 s, got {self.horizon}"),
            (0 < self.dt_look <= self.horizon, f"dt_look must be in (0, horizon], got {self.dt_look}"),
            (int(self.replan) == self.replan >= 1, f"replan must be an integer >= 1, got {self.replan}"),
            (int(self.n_dirs) == self.n_dirs >= 1, f"n_dirs must be an integer >= 1, got {self.n_dirs}"),
            (int(self.sweeps) == self.sweeps >= 0, f"sweeps must be an integer >= 0, got {self.sweeps}"),
            (self.wd >= 0, f"wd must be >= 0, got {self.wd}"),
            (0 <= self.settle < math.inf, f"settle must be >= 0 s, got {self.settle}"),
        )
        for ok, msg in checks:
            if not ok:
                raise ValueError(f"{self.name}: {msg}")
        try:
            self._durs = np.array([float(f) for f in str(self.stops).split("+") if f], np.float64)
        except ValueError:
            self._durs = np.empty(0)
        if not (self._durs.size and np.all((self._durs > 0) & (self._durs <= 1))):
            raise ValueError(
                f"{self.name}: stops must be '+'-separated fractions in (0, 1], got {self.stops!r}"
            )
        self._prior_advs = [registry.build("adversary", s) for s in str(self.priors).split("+") if s]
        self._plan: np.ndarray | None = None

    def robot_k(self, sim) -> float:
        """The k of the modelled robot."""
        return model_k(sim, self.k)

    def reset(self, sim) -> None:
        """Per-world state (held plan, its stop times, its start, the step last planned) as batch-first arrays,
        so a VecEnv's per-world reset (:func:`navgame.envs.vec.reset_rows`) keeps the running worlds'."""
        self._alloc(sim.state)
        for a in self._prior_advs:
            a.reset(sim)

    def _alloc(self, s) -> None:
        """No plan yet in any world: standing still, "moving throughout", never planned."""
        B, m, n = s.obstacles.shape
        self._plan = np.zeros((B, m, n))
        self._stop = np.full((B, m), float(self.horizon))
        self._t0 = s.t.copy()
        self._last = np.full(B, -1, np.int64)

    def act(self, sim):
        return self.act_in(sim, np.ones(sim.batch_size, bool))

    def act_in(self, sim, worlds):
        """As :meth:`act`, planning only in ``worlds`` (the others keep their held plans)."""
        s, p = sim.state, sim.params
        B, m, n = s.obstacles.shape
        if n != 2:
            raise ValueError(f"{self.name}: planar worlds only (n = 2), got n = {n}")
        vo = sim.v_obstacle_max
        H = float(self.horizon)
        if self._plan is None or self._plan.shape != (B, m, n):
            self._alloc(s)
        # a second call at the same step (a VecEnv's restart) plays the plan made at the first
        active = worlds & ~sim.done & (s.steps % int(self.replan) == 0) & (self._last != s.steps)
        if active.any():
            cand = [np.asarray(a.act(sim), np.float64) for a in self._prior_advs] + [np.zeros((B, m, n))]
            pri = np.stack(cand, axis=1)
            nrm = np.linalg.norm(pri, axis=-1, keepdims=True)
            cap = vo[:, None, None, None]
            pstop = np.full(pri.shape[:3], H)
            if self.arrive:  # each prior also as "go at full speed to its one-step target, then stop"
                arr = np.minimum(nrm[..., 0] * p.dt / np.maximum(cap[..., 0], 1e-300), H)
                pri = np.concatenate([pri, pri], axis=1)
                pstop = np.concatenate([pstop, arr], axis=1)
                nrm = np.concatenate([nrm, nrm], axis=1)
            pri = np.where(nrm > cap, pri * cap / np.maximum(nrm, 1e-300), pri)
            # the held plan's remaining motion: a full-horizon stop is "moving throughout"
            el = (s.t - self._t0)[:, None]
            held = np.where(self._stop >= H - 1e-9, H, np.maximum(self._stop - el, 0.0))
            stop = np.ascontiguousarray(np.where(active[:, None], held, self._stop))
            inv = 1.0 / p.rho0
            plan = np.ascontiguousarray(self._plan * inv)
            lookahead_plan(
                np.ascontiguousarray(s.robot * inv),
                np.ascontiguousarray(s.obstacles * inv),
                np.ascontiguousarray(s.target * inv),
                active,
                np.asarray(p.obstacle_radii, np.float64) * inv,
                p.target_radius * inv,
                self.robot_k(sim),
                sim.v_robot_max * inv,
                vo * inv,
                H + float(self.settle),
                float(self.dt_look),
                p.separation * inv,
                float(self.wd),
                np.ascontiguousarray(pri * inv),
                np.ascontiguousarray(pstop),
                plan,
                stop,
                int(self.n_dirs),
                self._durs * H,
                int(self.sweeps),
                np.empty(B),
            )
            self._plan = plan * p.rho0
            self._stop = stop
            self._t0 = np.where(active, s.t, self._t0)
            self._last = np.where(active, s.steps, self._last)
        # obstacle j moves for the first stop[j] s after its world's last replan (a partial last step)
        frac = np.clip((self._stop - (s.t - self._t0)[:, None]) / p.dt, 0.0, 1.0)
        frac = np.where(self._stop >= H - 1e-9, 1.0, frac)
        return self._plan * frac[..., None]


@dataclass
class Snare(Trap):
    """:class:`Trap` tuned to build a *static* trap at high speed ratios: plans may park obstacles.

    At ratio >= 4 the robot is past the obstacles in a few seconds unless it comes to rest in a spurious
    minimum of phi, where its speed no longer matters. Three changes to the look-ahead aim at that: every
    heading of the coordinate ascent is also tried for only part of the horizon and then standing still
    (``stops``: a formation the obstacles reach and hold), every prior is also tried as "go at full speed to
    its one-step target, then stop" (``arrive``: the pocket, cage and cup formations parked), and after the
    ``horizon`` the obstacles freeze while the robot runs on ``settle`` s, so a plan only scores as a block
    if the robot stays blocked once the obstacles stop (a static trap, not a dynamic delay). The horizon is
    5 s (the robot's whole unobstructed approach, ~1.2 rho0 at 0.3 rho0/s) and the priors add ``pocket`` and
    ``cupguard``. Cost about 3-3.5x the trap's (1.8-2.1 ms per world-step on a core shared with other jobs,
    the trap 0.6 there). Measured (swarm4, 100 held-out starts, horizon 1200, ratios 2.83 / 4 / 5.66 / 8):
    capture 0.00 / 0.36 / 0.71 / 0.81 against navfn k = 2 (trap 0.43 / 0.66 / 0.78 / 0.82; widecup 0.70 at
    4), 0.43 / 0.59 / 0.67 / 0.72 against k = 10 (trap 0.41 / 0.52 / 0.68 / 0.78: no significant
    difference), 1.0 against k = 1000 (no gain, as the trap). Other parameters as :class:`Trap`.

    ==================  ======================================  ==========================================
    parameter           default                                 meaning
    ==================  ======================================  ==========================================
    horizon             5.0                                     look-ahead while the obstacles move (s)
    settle              2.0                                     then obstacles still, robot runs on (s)
    stops               "1+0.5+0.25"                            heading durations (fractions of horizon)
    arrive              True                                    priors also parked at their targets
    priors              "intercept+cage+pocket+cupguard"        strategies seeding the plan
    ==================  ======================================  ==========================================
    """

    horizon: float = 5.0
    settle: float = 2.0
    stops: str = "1+0.5+0.25"
    arrive: bool = True
    priors: str = "intercept+cage+pocket+cupguard"
    name = "snare"


STRATEGIES = {
    "intercept": Interceptor,
    "hugguard": HugGuard,
    "cupguard": CupGuard,
    "guard": WideGuard,
    "pocket": Pocket,
    "shieldcup": ShieldCup,
    "cage": Cage,
    "widecup": WideCup,
    "leadcup": LeadCup,
    "switch": RatioSwitch,
    "trap": Trap,
    "snare": Snare,
}
__all__ = [
    "Interceptor",
    "HugGuard",
    "CupGuard",
    "WideGuard",
    "Pocket",
    "ShieldCup",
    "Cage",
    "WideCup",
    "LeadCup",
    "RatioSwitch",
    "Trap",
    "Snare",
    "STRATEGIES",
]


for _name, _cls in (
    ("intercept", Interceptor),
    ("hugguard", HugGuard),
    ("cupguard", CupGuard),
    ("guard", WideGuard),
    ("pocket", Pocket),
    ("shieldcup", ShieldCup),
    ("cage", Cage),
    ("widecup", WideCup),
    ("leadcup", LeadCup),
    ("switch", RatioSwitch),
    ("trap", Trap),
    ("snare", Snare),
):
    registry.register("adversary", _name, _cls, source="navgame")
