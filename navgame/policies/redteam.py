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
==============  ===========================================================================================
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from navgame import registry
from navgame.policies.adversaries import Adversary, track


def _unit(v, eps=1e-12):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, eps), n[..., 0]


def _rot(theta):
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _perp(u):
    return np.stack([-u[..., 1], u[..., 0]], axis=-1)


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


STRATEGIES = {"intercept": Interceptor, "hugguard": HugGuard, "cupguard": CupGuard, "guard": WideGuard}
__all__ = ["Interceptor", "HugGuard", "CupGuard", "WideGuard", "STRATEGIES"]


for _name, _cls in (
    ("intercept", Interceptor),
    ("hugguard", HugGuard),
    ("cupguard", CupGuard),
    ("guard", WideGuard),
):
    registry.register("adversary", _name, _cls, source="navgame")
