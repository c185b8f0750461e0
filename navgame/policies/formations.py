"""The red team's formations: feedback strategies that place the obstacles on slots about the target or a
virtual centre, recomputed every step from the world's state (no plan, no forecast).

Every strategy returns velocities in world units and scales by the PER-WORLD cap ``sim.v_obstacle_max`` (or
returns a one-step tracking velocity, :func:`navgame.policies.adversaries.track`, that the simulator clips to
it), so one batch may mix speed ratios. Lengths in options are in units of ``rho0``. Planar worlds (n = 2).
Deterministic. :mod:`navgame.policies.redteam` registers them, with the presets (named option sets) built on
them; its table says what each registered name does.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numba
import numpy as np

from navgame.policies.adversaries import Adversary, track

__all__ = ["Interceptor", "HugGuard", "Pocket", "ShieldCup", "Cage", "assign_slots"]


def _unit(v, eps=1e-12):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, eps), n[..., 0]


def _rot(theta):
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


_PERMS: dict[int, np.ndarray] = {}


def _perms(m: int) -> np.ndarray:
    """Every permutation of ``range(m)``, (m!, m), in itertools order."""
    if m not in _PERMS:
        _PERMS[m] = np.array(list(itertools.permutations(range(m))), dtype=np.int64)
    return _PERMS[m]


@numba.njit(cache=True)
def _argmin_cost(pos, ref, weights, power, perms):  # pragma: no cover - compiled
    """perm index (B,) minimising sum_j w_j |pos_perm[j] - ref_j|^power; the numpy expression's operations in its
    order (the distance as sqrt(dx^2 + dy^2 ...), the terms added j = 0, 1, ...), so the same bits; ties: the
    first permutation."""
    B, m, n = pos.shape
    P = perms.shape[0]
    out = np.empty(B, np.int64)
    d = np.empty((m, m))
    for b in range(B):
        for j in range(m):
            for i in range(m):
                acc = 0.0
                for k in range(n):
                    t = pos[b, i, k] - ref[b, j, k]
                    acc += t * t
                d[j, i] = np.sqrt(acc)
        best = 0
        best_cost = np.inf
        for q in range(P):
            c = 0.0
            for j in range(m):
                x = d[j, perms[q, j]]
                c += weights[j] * (x * x if power == 2.0 else x**power)
            if c < best_cost:
                best_cost = c
                best = q
        out[b] = best
    return out


def _best_assignment(pos, ref, weights, power=2.0):
    """perm (B, m): slot j gets obstacle perm[b, j], minimising sum_j w_j |pos - ref_j|^power (all m!)."""
    perms = _perms(pos.shape[1])
    w = np.ascontiguousarray(weights, dtype=np.float64)
    idx = _argmin_cost(
        np.ascontiguousarray(pos, np.float64), np.ascontiguousarray(ref, np.float64), w, float(power), perms
    )
    return perms[idx]


def assign_slots(pos, slots, weights, power=2.0):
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
        ref = assign_slots(s.obstacles, slots, w)
        if not self.route:
            return ref
        clear = p.target_radius + np.asarray(p.obstacle_radii).max() + 2 * p.separation
        return _route_around(sim, s.obstacles, ref, s.target, clear)

    def act(self, sim):
        return track(sim, self.refs(sim))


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
        return track(sim, assign_slots(sim.state.obstacles, slots, w, self.power))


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
