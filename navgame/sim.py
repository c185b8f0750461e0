"""BatchSim: B sphere-world games at once, batch-first, one numba kernel per step.

One step of length ``dt`` holds the obstacles' velocity commands (zero-order hold, as an RL action is) and
integrates the robot's feedback law in *substeps* bounded by the clearance:

* the robot never moves more than ``substep_fraction`` (default 0.5) of its current clearance in one
  substep, nor more than that fraction of its free path to any sphere *in that sphere's moving frame* (robot
  and obstacle both move on straight lines within a substep), so neither its own motion nor an obstacle's can
  carry it across a surface within a substep (no tunnelling, at any k); in the repulsive layer (about
  ``0.15/k`` thick) this takes many substeps, hence the large budget ``max_substeps`` (4096 per step);
  if the clearance is so small that the substep budget ``max_substeps`` would run out, the robot is slowed
  instead of stepping further; coming within ``1e-8 rho0`` of a surface counts as contact (a collision), and
  so does running out of substeps while driving into a surface less than ``1e-6 rho0`` ahead, so a law that
  drives into an obstacle is counted, not stalled;
* collisions are detected *continuously*: within a substep robot and obstacles move on straight lines, and the
  closest approach of the relative segment is checked against the obstacle radius;
* capture is detected the same way: the robot reaches the target sphere's surface (within ``capture_tol``)
  or its relative path crosses it;
* obstacles are kept valid whatever they are told: each obstacle in turn moves, slides along (is projected
  out of) any sphere it would come within ``separation`` of, and stays put if sliding does not help; the
  target yields the same way. The state is therefore valid (Assumption 2 with ``delta + sqrt(eps) =
  separation``) after every substep. An adversary may still corner the robot: that is a collision, counted.

Events per world: ``CAPTURE``, ``COLLISION`` (``collided_with``: 0 the workspace boundary, ``j + 1``
obstacle j), ``TIMEOUT`` after ``horizon`` steps. Finished worlds are frozen until :meth:`BatchSim.reset`.
No Python loop runs over worlds; the kernel runs worlds in parallel threads for large B, each world
independently, so results do not depend on the batch composition or the thread count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame import rng
from navgame.navfn import _eval_point
from navgame.world import InvalidWorldError, SphereWorld, pairwise_gaps

if TYPE_CHECKING:
    from navgame.controllers import Controller
    from navgame.motion import TargetMotion

__all__ = ["SimParams", "BatchSim", "RUNNING", "CAPTURE", "COLLISION", "TIMEOUT", "OUTCOME_NAMES"]

FloatArray = NDArray[np.float64]

RUNNING, CAPTURE, COLLISION, TIMEOUT = 0, 1, 2, 3
OUTCOME_NAMES = {RUNNING: "running", CAPTURE: "capture", COLLISION: "collision", TIMEOUT: "timeout"}

KINEMATICS = {"single": 0, "unicycle": 1}
_CONTACT = 1e-8
"""Contact distance, relative to rho0: a robot this close to a surface has collided. The substep bounds
slow a robot geometrically as it nears a surface, so a law that drives into an obstacle (greedy, say) would
otherwise stall a hair's breadth away instead of being counted; the navigation function's repulsive layer
(about 0.15/k thick) stays far above it for any k up to 1e6."""
_STALL = 1e-6
"""A robot whose substep budget ran out while its law drives it into a surface closer than this (relative to
rho0, along its motion) has reached it: a collision. The navigation function points out of its repulsive
layer, so this does not apply to it for k up to 1e5."""
_PARALLEL_MIN = 256


@dataclass(frozen=True)
class SimParams:
    """Geometry, speeds and integration settings shared by every world of a batch.

    ``speed_ratio`` is not a field: it is ``v_robot_max / v_obstacle_max`` (see :meth:`with_speed_ratio`).
    """

    rho0: float = 1.0
    obstacle_radii: tuple[float, ...] = (0.2, 0.2)
    target_radius: float = 0.1
    n: int = 2
    dt: float = 0.05
    horizon: int = 1000
    v_robot_max: float = 0.3
    v_obstacle_max: float = 0.1
    v_target_max: float = 0.05
    separation: float = 0.02
    capture_tol: float = 1e-3
    max_substeps: int = 4096
    substep_fraction: float = 0.5
    kinematics: str = "single"
    lookahead: float = 0.02
    omega_max: float = 8.0
    report_k: float = 10.0
    """k used to report phi (state ``phi``) whatever the controller is.

    The navigation function is always evaluated on the world scaled to ``rho0 = 1`` (phi is not
    scale-invariant: in centimetres ``J`` is ``1e8`` times larger), so a given k means the same in every
    scenario. ``navgame certify`` reports the provable k for the world in its own units and scaled."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacle_radii", tuple(float(r) for r in self.obstacle_radii))
        checks = {
            "rho0": self.rho0 > 0,
            "target_radius": 0 < self.target_radius < self.rho0,
            "n": self.n in (2, 3),
            "dt": self.dt > 0,
            "horizon": self.horizon >= 1,
            "v_robot_max": self.v_robot_max > 0,
            "v_obstacle_max": self.v_obstacle_max >= 0,
            "v_target_max": self.v_target_max >= 0,
            "separation": self.separation >= 0,
            "capture_tol": self.capture_tol > 0,
            "max_substeps": self.max_substeps >= 1,
            "substep_fraction": 0 < self.substep_fraction < 1,
            "lookahead": self.lookahead > 0,
            "omega_max": self.omega_max > 0,
            "report_k": self.report_k >= 1,
        }
        for name, ok in checks.items():
            val = getattr(self, name)
            if not ok or (isinstance(val, float) and not math.isfinite(val)):
                raise ValueError(f"SimParams.{name} = {val!r} is out of range; see the SimParams docstring")
        if any(not (r > 0 and math.isfinite(r)) for r in self.obstacle_radii):
            raise ValueError(f"obstacle radii must be finite and > 0, got {self.obstacle_radii}")
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"kinematics must be one of {sorted(KINEMATICS)}, got {self.kinematics!r}")

    @property
    def m(self) -> int:
        """Number of obstacles."""
        return len(self.obstacle_radii)

    @property
    def speed_ratio(self) -> float:
        """``v_robot_max / v_obstacle_max`` (inf for immobile obstacles)."""
        return self.v_robot_max / self.v_obstacle_max if self.v_obstacle_max > 0 else math.inf

    def with_speed_ratio(self, ratio: float) -> SimParams:
        """Same obstacle speed cap, robot speed cap set to ``ratio * v_obstacle_max``."""
        if not (ratio > 0 and math.isfinite(ratio)):
            raise ValueError(f"speed ratio must be a positive finite number, got {ratio}")
        return replace(self, v_robot_max=ratio * self.v_obstacle_max)

    def replace(self, **changes: Any) -> SimParams:
        """A copy with fields replaced; unknown names are an error."""
        names = {f.name for f in fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise TypeError(f"unknown SimParams field(s) {sorted(unknown)}; known: {sorted(names)}")
        return replace(self, **changes)


# ------------------------------------------------------------------------------------------- kernel


@numba.njit(cache=True, inline="always")
def _norm(v):  # type: ignore[no-untyped-def]
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    return math.sqrt(s)


@numba.njit(cache=True)
def _obstacle_ok(j, pos, obst, orad, target, r_t, rho0, sep):  # type: ignore[no-untyped-def]
    """Is obstacle j valid at ``pos`` against the boundary, the target and the other obstacles?"""
    if _norm(pos) > rho0 - orad[j] - sep:
        return False
    n = pos.shape[0]
    d2 = 0.0
    for a in range(n):
        d2 += (pos[a] - target[a]) ** 2
    if math.sqrt(d2) < orad[j] + r_t + sep:
        return False
    for i in range(obst.shape[0]):
        if i == j:
            continue
        d2 = 0.0
        for a in range(n):
            d2 += (pos[a] - obst[i, a]) ** 2
        if math.sqrt(d2) < orad[j] + orad[i] + sep:
            return False
    return True


@numba.njit(cache=True)
def _slide(j, pos, obst, orad, target, r_t, rho0, sep):  # type: ignore[no-untyped-def]
    """Project ``pos`` out of every sphere obstacle j is too close to (in place), a few sweeps."""
    n = pos.shape[0]
    pad = 1e-9 * rho0
    for _ in range(3):
        nrm = _norm(pos)
        lim = rho0 - orad[j] - sep - pad
        if nrm > lim:
            for a in range(n):
                pos[a] *= lim / nrm
        d2 = 0.0
        for a in range(n):
            d2 += (pos[a] - target[a]) ** 2
        d = math.sqrt(d2)
        need = orad[j] + r_t + sep + pad
        if d < need and d > 0:
            for a in range(n):
                pos[a] = target[a] + (pos[a] - target[a]) * need / d
        for i in range(obst.shape[0]):
            if i == j:
                continue
            d2 = 0.0
            for a in range(n):
                d2 += (pos[a] - obst[i, a]) ** 2
            d = math.sqrt(d2)
            need = orad[j] + orad[i] + sep + pad
            if d < need and d > 0:
                for a in range(n):
                    pos[a] = obst[i, a] + (pos[a] - obst[i, a]) * need / d


@numba.njit(cache=True)
def _target_ref(mode, tp, t, cur, out):  # type: ignore[no-untyped-def]
    """Reference target position at time t for target-motion ``mode`` with per-world params ``tp``."""
    n = cur.shape[0]
    if mode == 1:  # circular: c + R (cos(wt + ph), sin(wt + ph), 0)
        ang = tp[2 * n] * t + tp[2 * n + 1]
        for a in range(n):
            out[a] = tp[a]
        out[0] += tp[n] * math.cos(ang)
        out[1] += tp[n] * math.sin(ang)
    elif mode == 2:  # oscillating: c + a sin(wt + ph)
        sv = math.sin(tp[2 * n] * t + tp[2 * n + 1])
        for a in range(n):
            out[a] = tp[a] + tp[n + a] * sv
    else:
        for a in range(n):
            out[a] = cur[a]


@numba.njit(cache=True)
def _robot_velocity(
    ctrl, cp, x, heading_pt, obst, orad, orad_s, target, r_t, rho0, vmax, ext, scratch, nbuf, nobs
):  # type: ignore[no-untyped-def]  # noqa: E501
    """Desired velocity of the (look-ahead point of the) robot for controller ``ctrl``; writes ``scratch[1]``."""
    n = x.shape[0]
    u = scratch[1]
    if ctrl == 0:  # navigation function: u = -min(vmax, c |grad phi|) grad phi / |grad phi|
        _lp, lg = _eval_scaled(heading_pt, obst, orad_s, target, r_t, rho0, cp[0], scratch, nbuf, nobs)
        if cp[1] < math.inf:
            lg -= math.log(rho0)  # chain rule: grad in world units = grad in rho0 units / rho0
        if not (lg > -math.inf) or lg != lg:
            for a in range(n):
                u[a] = 0.0
            return
        speed = vmax
        if cp[1] < math.inf:  # log gain
            e = cp[1] + lg
            if e < math.log(vmax):
                speed = math.exp(e)
        for a in range(n):
            u[a] = -speed * scratch[0, a]
    elif ctrl == 1:  # Khatib potential field: attractive to x_T, repulsive within d0 of each surface
        k_att, k_rep, d0 = cp[0], cp[1], cp[2]
        for a in range(n):
            u[a] = -k_att * (heading_pt[a] - target[a])
        for j in range(orad.shape[0]):
            d2 = 0.0
            for a in range(n):
                d2 += (heading_pt[a] - obst[j, a]) ** 2
            dc = math.sqrt(d2)
            d = dc - orad[j]
            if d < d0 and d > 0:
                f = k_rep * (1.0 / d - 1.0 / d0) / (d * d)
                for a in range(n):
                    u[a] += f * (heading_pt[a] - obst[j, a]) / dc
        xn = _norm(heading_pt)
        d = rho0 - xn
        if d < d0 and d > 0 and xn > 0:
            f = k_rep * (1.0 / d - 1.0 / d0) / (d * d)
            for a in range(n):
                u[a] -= f * heading_pt[a] / xn
        un = _norm(u)
        if un > vmax:
            for a in range(n):
                u[a] *= vmax / un
    elif ctrl == 2:  # greedy pursuit of the target center, speed capped
        d2 = 0.0
        for a in range(n):
            u[a] = target[a] - heading_pt[a]
            d2 += u[a] * u[a]
        d = math.sqrt(d2)
        for a in range(n):
            u[a] = vmax * u[a] / d if d > 0 else 0.0
    else:  # external velocity, held over the step
        for a in range(n):
            u[a] = ext[a]


@numba.njit(cache=True)
def _eval_scaled(x, obst, orad_s, target, r_t, rho0, k, scratch, nbuf, nobs):  # type: ignore[no-untyped-def]
    """phi on the world scaled to rho0 = 1, so that k means the same in every scenario.

    Returns (log phi, log |grad phi| in rho0 units) and writes the direction into ``scratch[0]``;
    ``orad_s`` are the radii over rho0, ``nbuf`` (2, n) and ``nobs`` (m, n) work buffers.
    """
    n = x.shape[0]
    inv = 1.0 / rho0
    for a in range(n):
        nbuf[0, a] = x[a] * inv
        nbuf[1, a] = target[a] * inv
    for j in range(orad_s.shape[0]):
        for a in range(n):
            nobs[j, a] = obst[j, a] * inv
    return _eval_point(nbuf[0], nobs, orad_s, nbuf[1], r_t * inv, 1.0, k, scratch, 0)


@numba.njit(cache=True)
def _free_path_boundary(x, d, rho0):  # type: ignore[no-untyped-def]
    """Distance along ``d`` (any nonzero length; 0 gives inf) from ``x`` to the workspace boundary."""
    n = x.shape[0]
    dd = 0.0
    b0 = 0.0
    xx = 0.0
    for a in range(n):
        dd += d[a] * d[a]
        b0 += x[a] * d[a]
        xx += x[a] * x[a]
    if dd == 0.0:
        return math.inf
    dn = math.sqrt(dd)
    b0 /= dn
    return max(-b0 + math.sqrt(max(b0 * b0 - (xx - rho0 * rho0), 0.0)), 0.0)


@numba.njit(cache=True)
def _free_path_sphere(x, w, wn, center, radius):  # type: ignore[no-untyped-def]
    """Distance along ``w`` (norm ``wn``) from ``x`` to the sphere (inf if the ray misses or moves away)."""
    n = x.shape[0]
    pb = 0.0
    pp = 0.0
    for a in range(n):
        pa = x[a] - center[a]
        pb += pa * w[a]
        pp += pa * pa
    pb /= wn
    if pb >= 0.0:
        return math.inf
    disc = pb * pb - (pp - radius * radius)
    if disc < 0.0:
        return math.inf
    return max(-pb - math.sqrt(disc), 0.0)


@numba.njit(cache=True)
def _seg_min_dist(p0, dp, n):  # type: ignore[no-untyped-def]
    """min over tau in [0,1] of |p0 + tau dp| and the end distance."""
    pp = 0.0
    pd = 0.0
    dd = 0.0
    for a in range(n):
        pp += p0[a] * p0[a]
        pd += p0[a] * dp[a]
        dd += dp[a] * dp[a]
    tau = 0.0
    if dd > 0:
        tau = min(1.0, max(0.0, -pd / dd))
    m2 = pp + 2 * tau * pd + tau * tau * dd
    e2 = pp + 2 * pd + dd
    return math.sqrt(max(m2, 0.0)), math.sqrt(max(e2, 0.0))


@numba.njit(cache=True)
def _step_world(
    b, x, theta, obst, target, t, outcome, hit, min_clear, vel_out, phi_out,
    ovel, ext, tmode, tparams, waypoints, wp_idx,
    orad, r_t, rho0, dt, vr, vt, sep, tol, max_sub, eta, kin, look, wmax, ctrl, cp, report_k, steps, horizon,
    W, orad_s,
):  # type: ignore[no-untyped-def]  # fmt: skip
    n = x.shape[1]
    m = orad.shape[0]
    if outcome[b] != 0:
        return
    # work rows of W (allocated once per thread by the caller): no heap allocation per world-step
    scratch = W[0:2]
    nbuf = W[2:4]
    ref = W[4]
    pt = W[5]
    newpos = W[6]
    x_old = W[7]
    t_old = W[8]
    dirv = W[9]
    rel = W[10]
    drel = W[11]
    x_start = W[12]
    nobs = W[13 : 13 + m]
    o_old = W[13 + m : 13 + 2 * m]
    for a in range(n):
        x_start[a] = x[b, a]
    xb = x[b]
    ob = obst[b]
    tb = target[b]
    rem = dt
    h_min = dt / (16 * max_sub)  # floor of a substep; the budget max_sub still bounds the work
    sub = 0
    while rem > 1e-15 * dt and sub < max_sub:
        sub += 1
        # --- clearance of the robot
        clear = rho0 - _norm(xb)
        nearest = 0  # 0: the boundary, j + 1: obstacle j
        for j in range(m):
            d2 = 0.0
            for a in range(n):
                d2 += (xb[a] - ob[j, a]) ** 2
            c = math.sqrt(d2) - orad[j]
            if c < clear:
                clear = c
                nearest = j + 1
        if clear < min_clear[b]:
            min_clear[b] = clear
        # --- robot command (at the look-ahead point for the unicycle)
        if kin == 1:
            pt[0] = xb[0] + look * math.cos(theta[b])
            pt[1] = xb[1] + look * math.sin(theta[b])
        else:
            for a in range(n):
                pt[a] = xb[a]
        _robot_velocity(ctrl, cp, xb, pt, ob, orad, orad_s, tb, r_t, rho0, vr[b], ext[b], scratch, nbuf, nobs)
        u = scratch[1]
        vlin = 0.0
        omega = 0.0
        if kin == 1:
            ct = math.cos(theta[b])
            st = math.sin(theta[b])
            vlin = u[0] * ct + u[1] * st
            omega = (-u[0] * st + u[1] * ct) / look
            vlin = min(vr[b], max(-vr[b], vlin))
            omega = min(wmax, max(-wmax, omega))
            speed = abs(vlin)
        else:
            speed = _norm(u)
        # --- substep length: in the frame of each obstacle (moving on a straight line within the substep)
        # the robot moves along w_j = u - v_j; it may cover at most `eta` of the free path along w_j before
        # that obstacle's sphere, and of the free path along u before the boundary. Moving away from a surface
        # is not limited; closing in shrinks the substeps geometrically, so no substep crosses a surface.
        h = rem
        scale = 1.0
        if kin == 1:
            dirv[0] = vlin * math.cos(theta[b])
            dirv[1] = vlin * math.sin(theta[b])
        else:
            for a in range(n):
                dirv[a] = u[a]
        free = _free_path_boundary(xb, dirv, rho0)
        if speed > 0 and eta * free / speed < h:
            h = eta * free / speed
        # accuracy: the feedback law is re-evaluated every half clearance, down to the scale it varies on
        # (the navigation function's repulsive layer, ~0.15/k thick; 1e-3 rho0 for the other laws)
        acc = max(clear, (1e-3 / cp[0] if ctrl == 0 else 1e-3) * rho0)
        if speed > 0 and eta * acc / speed < h:
            h = eta * acc / speed
        for j in range(m):
            if speed > 0:  # the robot's own free path (static frame): bounds the slowed step below
                free = min(free, _free_path_sphere(xb, dirv, speed, ob[j], orad[j]))
            w2 = 0.0
            for a in range(n):
                rel[a] = dirv[a] - ovel[b, j, a]
                w2 += rel[a] * rel[a]
            if w2 > 0:
                wn = math.sqrt(w2)
                fj = _free_path_sphere(xb, rel, wn, ob[j], orad[j])
                if eta * fj / wn < h:
                    h = eta * fj / wn
        floored = False
        if sub == max_sub:
            h = rem
            floored = True
        elif h < h_min:
            h = min(h_min, rem)
            floored = True
        if floored and speed > 0 and speed * h > eta * free:
            scale = (
                eta * free / (speed * h)
            )  # out of budget: slow the robot rather than let it jump a surface
        tnow = t[b] + (dt - rem)
        # --- target moves (yields if it would touch an obstacle)
        for a in range(n):
            t_old[a] = tb[a]
        if tmode != 0 and vt > 0:
            if tmode == 3:
                wp = waypoints[b, wp_idx[b]]
                for a in range(n):
                    ref[a] = wp[a]
                dd = 0.0
                for a in range(n):
                    dd += (ref[a] - tb[a]) ** 2
                if math.sqrt(dd) <= vt * h:
                    wp_idx[b] = (wp_idx[b] + 1) % waypoints.shape[1]
            else:
                _target_ref(tmode, tparams[b], tnow + h, tb, ref)
            dd = 0.0
            for a in range(n):
                newpos[a] = ref[a] - tb[a]
                dd += newpos[a] ** 2
            dn = math.sqrt(dd)
            lim = vt * h
            f = 1.0 if dn <= lim else lim / dn
            for a in range(n):
                newpos[a] = tb[a] + f * newpos[a]
            ok = _norm(newpos) <= rho0 - r_t - sep
            if ok:
                for j in range(m):
                    d2 = 0.0
                    for a in range(n):
                        d2 += (newpos[a] - ob[j, a]) ** 2
                    if math.sqrt(d2) < orad[j] + r_t + sep:
                        ok = False
                        break
            if ok:
                for a in range(n):
                    tb[a] = newpos[a]
        # --- obstacles move in turn, kept valid
        for j in range(m):
            for a in range(n):
                o_old[j, a] = ob[j, a]
        for j in range(m):
            moved = False
            for a in range(n):
                newpos[a] = ob[j, a] + ovel[b, j, a] * h
                if ovel[b, j, a] != 0.0:
                    moved = True
            if not moved:
                continue
            if not _obstacle_ok(j, newpos, ob, orad, tb, r_t, rho0, sep):
                _slide(j, newpos, ob, orad, tb, r_t, rho0, sep)
                if not _obstacle_ok(j, newpos, ob, orad, tb, r_t, rho0, sep):
                    continue
            for a in range(n):
                ob[j, a] = newpos[a]
        # --- robot moves
        for a in range(n):
            x_old[a] = xb[a]
        if kin == 1:
            xb[0] += scale * vlin * math.cos(theta[b]) * h
            xb[1] += scale * vlin * math.sin(theta[b]) * h
            theta[b] += omega * h
        else:
            for a in range(n):
                xb[a] += scale * u[a] * h
        rem -= h
        # --- events: collision (continuous), then capture
        contact = _CONTACT * rho0
        if scale < 1.0 and free < _STALL * rho0:
            # out of substeps while the law drives into a surface a micron away: it has reached it
            outcome[b] = 2
            hit[b] = nearest
        elif _norm(xb) >= rho0 - contact:
            outcome[b] = 2
            hit[b] = 0
        else:
            for j in range(m):
                for a in range(n):
                    rel[a] = x_old[a] - o_old[j, a]
                    drel[a] = (xb[a] - x_old[a]) - (ob[j, a] - o_old[j, a])
                dmin, _de = _seg_min_dist(rel, drel, n)
                if dmin < orad[j] + contact:
                    outcome[b] = 2
                    hit[b] = j + 1
                    break
        if outcome[b] == 0:
            # capture: the robot's path relative to the target reaches the sphere (within tol)
            for a in range(n):
                rel[a] = x_old[a] - t_old[a]
                drel[a] = (xb[a] - x_old[a]) - (tb[a] - t_old[a])
            dmin, de = _seg_min_dist(rel, drel, n)
            d0 = _norm(rel)
            if abs(de - r_t) <= tol:
                outcome[b] = 1
            elif d0 > r_t and dmin <= r_t + tol:
                outcome[b] = 1
            elif d0 < r_t and de >= r_t - tol:
                outcome[b] = 1
        if outcome[b] != 0:
            break
    t[b] += dt - rem
    c_end = rho0 - _norm(xb)
    for j in range(m):
        d2 = 0.0
        for a in range(n):
            d2 += (xb[a] - ob[j, a]) ** 2
        c = math.sqrt(d2) - orad[j]
        if c < c_end:
            c_end = c
    if c_end < min_clear[b]:
        min_clear[b] = c_end
    for a in range(n):
        vel_out[b, a] = (xb[a] - x_start[a]) / dt
    if outcome[b] == 2:
        phi_out[b] = 1.0
    else:
        lp, _lg = _eval_scaled(xb, ob, orad_s, tb, r_t, rho0, report_k, scratch, nbuf, nobs)
        phi_out[b] = math.exp(lp) if lp == lp else 1.0
    steps[b] += 1
    if outcome[b] == 0 and steps[b] >= horizon:
        outcome[b] = 3


@numba.njit(cache=True, parallel=True)
def _step_parallel(
    x, theta, obst, target, t, outcome, hit, min_clear, vel_out, phi_out, ovel, ext, tmode, tparams,
    waypoints, wp_idx, orad, r_t, rho0, dt, vr, vt, sep, tol, max_sub, eta, kin, look, wmax, ctrl, cp,
    report_k, steps, horizon, n_chunks,
):  # type: ignore[no-untyped-def]  # fmt: skip
    B, n = x.shape
    m = orad.shape[0]
    orad_s = orad / rho0
    n_chunks = max(1, min(B, n_chunks))
    for c in numba.prange(n_chunks):
        W = np.empty((13 + 2 * m, n))
        for b in range(c * B // n_chunks, (c + 1) * B // n_chunks):
            _step_world(
                b, x, theta, obst, target, t, outcome, hit, min_clear, vel_out, phi_out, ovel, ext, tmode,
                tparams, waypoints, wp_idx, orad, r_t, rho0, dt, vr, vt, sep, tol, max_sub, eta, kin, look,
                wmax, ctrl, cp, report_k, steps, horizon, W, orad_s,
            )  # fmt: skip


@numba.njit(cache=True)
def _step_serial(
    x, theta, obst, target, t, outcome, hit, min_clear, vel_out, phi_out, ovel, ext, tmode, tparams,
    waypoints, wp_idx, orad, r_t, rho0, dt, vr, vt, sep, tol, max_sub, eta, kin, look, wmax, ctrl, cp,
    report_k, steps, horizon,
):  # type: ignore[no-untyped-def]  # fmt: skip
    n = x.shape[1]
    m = orad.shape[0]
    orad_s = orad / rho0
    W = np.empty((13 + 2 * m, n))
    for b in range(x.shape[0]):
        _step_world(
            b, x, theta, obst, target, t, outcome, hit, min_clear, vel_out, phi_out, ovel, ext, tmode,
            tparams, waypoints, wp_idx, orad, r_t, rho0, dt, vr, vt, sep, tol, max_sub, eta, kin, look,
            wmax, ctrl, cp, report_k, steps, horizon, W, orad_s,
        )  # fmt: skip


@numba.njit(cache=True)
def _clip_rows(v, scale, vmax, outcome, per, out):  # type: ignore[no-untyped-def]
    """``out[r] = scale * v[r]`` with its norm clipped to ``vmax[w]`` of its world ``w = r // per``; rows of
    finished worlds get 0. Returns -1, or the first row with a non-finite entry (then nothing is written)."""
    R, n = v.shape
    for r in range(R):
        for a in range(n):
            if not math.isfinite(v[r, a]):
                return r
    for r in range(R):
        if outcome[r // per] != 0:
            for a in range(n):
                out[r, a] = 0.0
            continue
        s2 = 0.0
        for a in range(n):
            w = v[r, a] * scale
            s2 += w * w
        sp = math.sqrt(s2)
        cap = vmax[r // per]
        f = cap / sp if sp > cap else 1.0
        for a in range(n):
            out[r, a] = (v[r, a] * scale) * f
    return -1


# --------------------------------------------------------------------------------------- the class


@dataclass
class SimState:
    """The batch's state arrays (all batch-first); views, owned by the simulator."""

    robot: FloatArray
    heading: FloatArray
    obstacles: FloatArray
    target: FloatArray
    t: FloatArray
    steps: NDArray[np.int64]
    outcome: NDArray[np.int8]
    collided_with: NDArray[np.int64]
    min_clearance: FloatArray
    robot_velocity: FloatArray
    obstacle_velocity: FloatArray
    phi: FloatArray
    seeds: NDArray[np.int64]
    extra: dict[str, Any] = field(default_factory=dict)


class BatchSim:
    """B games of one scenario, stepped together.

    Parameters
    ----------
    params:
        Geometry, speed caps and integration settings (:class:`SimParams`).
    controller:
        The robot's controller (:mod:`navgame.controllers`); the navigation function by default.
    target_motion:
        How the target moves (:mod:`navgame.motion`); static by default.
    """

    def __init__(
        self,
        params: SimParams,
        controller: Controller | None = None,
        target_motion: TargetMotion | None = None,
    ) -> None:
        from navgame.controllers import NavFnController
        from navgame.motion import StaticTarget

        self.params = params
        self.controller = controller if controller is not None else NavFnController()
        self.target_motion = target_motion if target_motion is not None else StaticTarget()
        self._orad = np.asarray(params.obstacle_radii, dtype=np.float64)
        self.state: SimState | None = None

    # ---------------------------------------------------------------- set-up
    @property
    def batch_size(self) -> int:
        """Number of worlds B (0 before :meth:`reset`)."""
        return 0 if self.state is None else int(self.state.robot.shape[0])

    def reset(
        self,
        seeds: ArrayLike,
        robot: ArrayLike,
        obstacles: ArrayLike,
        target: ArrayLike,
        heading: ArrayLike | None = None,
    ) -> SimState:
        """Start B games from the given positions (validated); ``seeds`` (B,) key each world's randomness."""
        p = self.params
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        B = seeds.shape[0]
        robot = np.array(np.broadcast_to(np.asarray(robot, np.float64), (B, p.n)))
        obstacles = np.array(np.broadcast_to(np.asarray(obstacles, np.float64), (B, p.m, p.n)))
        target = np.array(np.broadcast_to(np.asarray(target, np.float64), (B, p.n)))
        world = SphereWorld(p.rho0, obstacles, self._orad, target, p.target_radius, separation=p.separation)
        if not np.all(world.contains(robot)):
            b = int(np.argmin(world.contains(robot)))
            raise InvalidWorldError(f"robot start {robot[b]} of world {b} is not in the free space")
        if heading is None:
            d = target - robot
            heading = np.arctan2(d[:, 1], d[:, 0])
        heading = np.array(np.broadcast_to(np.asarray(heading, np.float64), (B,)))
        self.state = SimState(
            robot=robot,
            heading=heading,
            obstacles=obstacles,
            target=target,
            t=np.zeros(B),
            steps=np.zeros(B, np.int64),
            outcome=np.zeros(B, np.int8),
            collided_with=np.full(B, -1, np.int64),
            min_clearance=np.full(B, np.inf),
            robot_velocity=np.zeros((B, p.n)),
            obstacle_velocity=np.zeros((B, p.m, p.n)),
            phi=np.zeros(B),
            seeds=seeds,
        )
        self._tmode, self._tparams, self._waypoints = self.target_motion.setup(p, target, seeds)
        self._wp_idx = np.zeros(B, np.int64)
        self._ext = np.zeros((B, p.n))
        self._v_robot = np.full(B, p.v_robot_max)
        self._v_obst = np.full(B, p.v_obstacle_max)
        self.controller.reset(self)
        self._prepare_kernel_args()
        self._update_phi()
        return self.state

    @property
    def v_robot_max(self) -> FloatArray:
        """Per-world robot speed caps (B,), ``params.v_robot_max`` unless :meth:`set_speed_caps` changed them."""
        return self._v_robot

    @property
    def v_obstacle_max(self) -> FloatArray:
        """Per-world obstacle speed caps (B,)."""
        return self._v_obst

    def set_speed_caps(
        self, idx: ArrayLike, v_robot_max: ArrayLike | None = None, v_obstacle_max: ArrayLike | None = None
    ) -> None:
        """Per-world speed caps for the worlds ``idx`` (a ratio curriculum, or all ratios of a sweep in one
        batch); they hold until the next :meth:`reset` (``reset_worlds`` keeps them)."""
        self._require()
        ii = np.asarray(idx, dtype=np.int64)
        for name, val, arr, lo in (("v_robot_max", v_robot_max, self._v_robot, 0.0),
                                   ("v_obstacle_max", v_obstacle_max, self._v_obst, -1.0)):  # fmt: skip
            if val is None:
                continue
            v = np.asarray(val, np.float64)
            if not np.all(np.isfinite(v)) or np.any(v <= lo):
                raise ValueError(f"{name} caps must be finite and {'> 0' if lo == 0 else '>= 0'}, got {v}")
            arr[ii] = v

    def reset_worlds(
        self,
        idx: ArrayLike,
        seeds: ArrayLike,
        robot: ArrayLike,
        obstacles: ArrayLike,
        target: ArrayLike,
        heading: ArrayLike | None = None,
    ) -> None:
        """Restart the worlds ``idx`` (in place, e.g. the auto-reset of a VecEnv); the others are untouched.

        ``seeds`` (K,), ``robot`` (K, n), ``obstacles`` (K, m, n), ``target`` (K, n) for the K worlds.
        """
        s = self._require()
        p = self.params
        idx = np.atleast_1d(np.asarray(idx, dtype=np.int64))
        K = idx.shape[0]
        if K == 0:
            return
        seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
        robot = np.asarray(robot, np.float64).reshape(K, p.n)
        obstacles = np.asarray(obstacles, np.float64).reshape(K, p.m, p.n)
        target = np.asarray(target, np.float64).reshape(K, p.n)
        world = SphereWorld(p.rho0, obstacles, self._orad, target, p.target_radius, separation=p.separation)
        if not np.all(world.contains(robot)):
            raise InvalidWorldError("a robot start passed to reset_worlds is not in the free space")
        if heading is None:
            d = target - robot
            heading = np.arctan2(d[:, 1], d[:, 0])
        s.robot[idx] = robot
        s.obstacles[idx] = obstacles
        s.target[idx] = target
        s.heading[idx] = heading
        s.seeds[idx] = seeds
        s.t[idx] = 0.0
        s.steps[idx] = 0
        s.outcome[idx] = RUNNING
        s.collided_with[idx] = -1
        s.min_clearance[idx] = np.inf
        s.robot_velocity[idx] = 0.0
        s.obstacle_velocity[idx] = 0.0
        _mode, tparams, waypoints = self.target_motion.setup(p, target, seeds)
        self._tparams[idx] = tparams
        self._waypoints[idx] = waypoints
        self._wp_idx[idx] = 0
        r0 = p.rho0
        w = SphereWorld(
            1.0, obstacles / r0, self._orad / r0, target / r0, p.target_radius / r0, validate=False
        )
        from navgame.navfn import evaluate

        s.phi[idx] = evaluate(w, robot / r0, p.report_k).phi

    def _update_phi(self) -> None:
        from navgame.navfn import evaluate

        s = self._require()
        r0 = self.params.rho0
        w = SphereWorld(1.0, s.obstacles / r0, self._orad / r0, s.target / r0, self.params.target_radius / r0,
                        validate=False)  # fmt: skip
        s.phi[:] = evaluate(w, s.robot / r0, self.params.report_k).phi

    def _require(self) -> SimState:
        if self.state is None:
            raise RuntimeError("call BatchSim.reset(...) before using the simulator")
        return self.state

    def world(self) -> SphereWorld:
        """The current sphere worlds (batch ``(B,)``), without re-validation."""
        s = self._require()
        p = self.params
        return SphereWorld(p.rho0, s.obstacles, self._orad, s.target, p.target_radius, p.separation, False)

    # ------------------------------------------------------------------ step
    def step(
        self,
        obstacle_velocity: ArrayLike,
        robot_velocity: ArrayLike | None = None,
        *,
        obstacle_scale: float = 1.0,
        robot_scale: float = 1.0,
    ) -> SimState:
        """Advance every running world by ``dt``.

        ``obstacle_velocity`` (B, m, n): velocities in world units per time, times ``obstacle_scale`` (pass
        actions in [-1, 1] with ``obstacle_scale=v_obstacle_max``), each clipped to ``v_obstacle_max``.
        ``robot_velocity`` (B, n): only for external controllers (default: ``controller.velocity(sim)``),
        times ``robot_scale``, clipped to ``v_robot_max``. NaN/inf or a wrong shape raise ``ValueError``.
        """
        s = self._require()
        p = self.params
        B = s.robot.shape[0]
        v = obstacle_velocity if isinstance(obstacle_velocity, np.ndarray) else np.asarray(obstacle_velocity)
        if v.shape != s.obstacle_velocity.shape:
            raise ValueError(
                f"obstacle velocities must have shape (B, m, n) = {(B, p.m, p.n)}, got {v.shape}"
            )
        if v.dtype != np.float64:
            v = v.astype(np.float64)
        bad = _clip_rows(v.reshape(B * p.m, p.n), float(obstacle_scale), self._v_obst, s.outcome, max(p.m, 1),
                         s.obstacle_velocity.reshape(B * p.m, p.n))  # fmt: skip
        if bad >= 0:
            raise ValueError(
                f"obstacle velocities contain NaN or inf (world {bad // p.m}, obstacle {bad % p.m}); the "
                "adversary must output finite numbers"
            )
        if self.controller.mode == 3:
            rv = self.controller.velocity(self) if robot_velocity is None else robot_velocity
            rv = np.asarray(rv, dtype=np.float64)
            if rv.shape != s.robot.shape:
                raise ValueError(f"robot velocities must have shape (B, n) = {s.robot.shape}, got {rv.shape}")
            if _clip_rows(rv, float(robot_scale), self._v_robot, s.outcome, 1, self._ext) >= 0:
                raise ValueError(
                    "robot velocities contain NaN or inf; the controller must output finite numbers"
                )
        if (
            B >= _PARALLEL_MIN
        ):  # chunks of worlds, one work buffer each (8 chunks per thread balance the load)
            _step_parallel(*self._kargs, 8 * numba.get_num_threads())
        else:
            _step_serial(*self._kargs)
        return s

    def _prepare_kernel_args(self) -> None:
        s = self._require()
        p = self.params
        self._kargs = (
            s.robot, s.heading, s.obstacles, s.target, s.t, s.outcome, s.collided_with, s.min_clearance,
            s.robot_velocity, s.phi, s.obstacle_velocity, self._ext, self._tmode, self._tparams, self._waypoints,
            self._wp_idx, self._orad, p.target_radius, p.rho0, p.dt, self._v_robot, p.v_target_max,
            p.separation, p.capture_tol, p.max_substeps, p.substep_fraction, KINEMATICS[p.kinematics],
            p.lookahead, p.omega_max, self.controller.mode, self.controller.params_array(), p.report_k,
            s.steps, p.horizon,
        )  # fmt: skip

    @property
    def done(self) -> NDArray[np.bool_]:
        """Per-world: has the episode ended (capture, collision or timeout)?"""
        return self._require().outcome != RUNNING


def random_valid_start(
    params: SimParams,
    seeds: ArrayLike,
    *,
    min_start_gap: float | None = None,
    max_rounds: int = 200,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Seeded random valid starts, one per seed: robot (B, n), obstacles (B, m, n), target (B, n).

    Target, obstacles and robot are placed in turn by rejection sampling (uniform in the workspace ball),
    every pair of spheres at least ``params.separation`` apart and the robot at least ``min_start_gap``
    (default ``2 * separation``) from every sphere. Vectorized over the batch; each world depends only on its
    seed.
    """
    p = params
    seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
    B = seeds.shape[0]
    gap = 2 * p.separation if min_start_gap is None else float(min_start_gap)
    orad = np.asarray(p.obstacle_radii, np.float64)
    radii = np.concatenate([[p.target_radius], orad])  # placement order: target, obstacles
    centers = np.full((B, p.m + 1, p.n), np.nan)
    K = 32

    def ball(stream: int, rmax: float) -> FloatArray:
        g = rng.normal(seeds, stream, (K, p.n))
        g /= np.linalg.norm(g, axis=-1, keepdims=True)
        r = rmax * rng.uniform(seeds, stream + 1, (K,)) ** (1.0 / p.n)
        return g * r[..., None]

    for i, r in enumerate(radii):
        todo = np.ones(B, bool)
        for rnd in range(max_rounds):
            cand = ball(1000 * i + 2 * rnd, p.rho0 - r - p.separation)  # (B, K, n)
            ok = np.ones((B, K), bool)
            for q in range(i):
                d = np.linalg.norm(cand - centers[:, q][:, None, :], axis=-1)
                ok &= d >= r + radii[q] + p.separation
            first = np.argmax(ok, axis=1)
            got = ok[np.arange(B), first] & todo
            centers[got, i] = cand[got, first[got]]
            todo &= ~got
            if not todo.any():
                break
        if todo.any():
            raise InvalidWorldError(
                f"could not place sphere {i} in {int(todo.sum())} world(s) after {max_rounds} rounds: the "
                "obstacles are too large or too many for the workspace"
            )
    todo = np.ones(B, bool)
    robot = np.full((B, p.n), np.nan)
    for rnd in range(max_rounds):
        cand = ball(777_000 + 2 * rnd, p.rho0 - gap)
        ok = np.ones((B, K), bool)
        for q in range(p.m + 1):
            d = np.linalg.norm(cand - centers[:, q][:, None, :], axis=-1)
            ok &= d >= radii[q] + gap
        first = np.argmax(ok, axis=1)
        got = ok[np.arange(B), first] & todo
        robot[got] = cand[got, first[got]]
        todo &= ~got
        if not todo.any():
            break
    if todo.any():
        raise InvalidWorldError("could not place the robot in the free space; shrink the obstacles")
    # sanity: the placement respects every pairwise gap
    g, _ = pairwise_gaps(p.rho0, centers[:, 1:], orad, centers[:, 0], p.target_radius)
    assert np.all(g >= p.separation - 1e-12)
    return robot, centers[:, 1:], centers[:, 0]
