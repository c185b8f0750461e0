"""The simulator's numba kernel: one step of B worlds (see :mod:`navgame.sim.batch` for the method).

Only numba code lives here. The entry points take the batch's arrays packed into a few tuples and parameter
arrays whose slots are named below (``FP_*`` floats, ``IP_*`` integers), so the signature is written once:

* ``state`` = (robot, heading, obstacles, target, t, steps, outcome, collided_with, min_clearance,
  robot_velocity, phi, capture_time): the batch state, updated in place;
* ``drive`` = (obstacle_velocity (B, m, n), external robot velocity (B, n), robot speed caps (B,));
* ``motion`` = (target params (B, 2n + 2), waypoints (B, W, n), waypoint index (B,));
* ``orad`` (m,) obstacle radii; ``fp``, ``ip`` the scalar settings; ``cp`` the robot law's parameters.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navgame.core.navfn_kernels import eval_point
from navgame.sim.geometry import free_path_boundary, free_path_sphere, norm, obstacle_ok, seg_min_dist, slide
from navgame.sim.params import (
    CAPTURE,
    COLLISION,
    CONTACT,
    RUNNING,
    STALL,
    TIMEOUT,
    Kinematics,
    RobotLaw,
    TargetLaw,
)

__all__ = ["FP", "IP", "step_serial", "step_parallel", "clip_rows"]

FP = (
    "target_radius",
    "rho0",
    "dt",
    "v_target_max",
    "separation",
    "capture_tol",
    "substep_fraction",
    "lookahead",
    "omega_max",
    "report_k",
)
"""Slots of the float parameter array ``fp``."""
IP = ("max_substeps", "kinematics", "robot_law", "horizon", "target_law", "capture_ends")
"""Slots of the integer parameter array ``ip``."""
FP_RT, FP_RHO0, FP_DT, FP_VT, FP_SEP, FP_TOL, FP_ETA, FP_LOOK, FP_WMAX, FP_REPORT_K = range(len(FP))
IP_MAX_SUB, IP_KIN, IP_LAW, IP_HORIZON, IP_TLAW, IP_CAPTURE_ENDS = range(len(IP))
_UNICYCLE = int(Kinematics.UNICYCLE)
_NAVFN, _PFIELD, _GREEDY = int(RobotLaw.NAVFN), int(RobotLaw.POTENTIAL_FIELD), int(RobotLaw.GREEDY)
_FILTERED = int(RobotLaw.FILTERED)
_T_STATIC, _T_CIRCLE, _T_OSC, _T_WAYPOINTS = (int(v) for v in TargetLaw)
N_WORK = 13
"""Work rows per thread besides 2 m rows for the obstacles."""


@numba.njit(cache=True)
def _target_ref(mode, tp, t, cur, out):
    """Reference target position at time t for target-motion ``mode`` with per-world params ``tp``."""
    n = cur.shape[0]
    if mode == _T_CIRCLE:  # circular: c + R (cos(wt + ph), sin(wt + ph), 0)
        ang = tp[2 * n] * t + tp[2 * n + 1]
        for a in range(n):
            out[a] = tp[a]
        out[0] += tp[n] * math.cos(ang)
        out[1] += tp[n] * math.sin(ang)
    elif mode == _T_OSC:  # oscillating: c + a sin(wt + ph)
        sv = math.sin(tp[2 * n] * t + tp[2 * n + 1])
        for a in range(n):
            out[a] = tp[a] + tp[n + a] * sv
    else:
        for a in range(n):
            out[a] = cur[a]


@numba.njit(cache=True)
def _robot_velocity(
    ctrl, cp, x, heading_pt, obst, orad, orad_s, target, r_t, rho0, vmax, ext, scratch, nbuf, nobs
):  # noqa: E501
    """Desired velocity of the (look-ahead point of the) robot for controller ``ctrl``; writes ``scratch[1]``."""
    n = x.shape[0]
    u = scratch[1]
    if ctrl == _NAVFN:  # navigation function: u = -min(vmax, c |grad phi|) grad phi / |grad phi|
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
    elif ctrl == _PFIELD:  # Khatib potential field: attractive to x_T, repulsive within d0 of each surface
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
        xn = norm(heading_pt)
        d = rho0 - xn
        if d < d0 and d > 0 and xn > 0:
            f = k_rep * (1.0 / d - 1.0 / d0) / (d * d)
            for a in range(n):
                u[a] -= f * heading_pt[a] / xn
        un = norm(u)
        if un > vmax:
            for a in range(n):
                u[a] *= vmax / un
    elif ctrl == _GREEDY:  # greedy pursuit of the target center, speed capped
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
def _eval_scaled(x, obst, orad_s, target, r_t, rho0, k, scratch, nbuf, nobs):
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
    return eval_point(nbuf[0], nobs, orad_s, nbuf[1], r_t * inv, 1.0, k, scratch, 0)


@numba.njit(cache=True)
def _step_world(b, state, drive, motion, orad, fp, ip, cp, W, orad_s):
    """Advance world ``b`` by one step (arguments: see the module docstring; ``W`` the thread's work rows)."""
    x, theta, obst, target, t, steps, outcome, hit, min_clear, vel_out, phi_out, cap_t = state
    ovel, ext, vr = drive
    tparams, waypoints, wp_idx = motion
    r_t, rho0, dt, vt, sep = fp[FP_RT], fp[FP_RHO0], fp[FP_DT], fp[FP_VT], fp[FP_SEP]
    tol, eta, look, wmax, report_k = fp[FP_TOL], fp[FP_ETA], fp[FP_LOOK], fp[FP_WMAX], fp[FP_REPORT_K]
    max_sub, kin, ctrl, horizon, tmode = ip[IP_MAX_SUB], ip[IP_KIN], ip[IP_LAW], ip[IP_HORIZON], ip[IP_TLAW]
    ends = ip[IP_CAPTURE_ENDS] != 0
    n = x.shape[1]
    m = orad.shape[0]
    if outcome[b] != RUNNING:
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
    nobs = W[N_WORK : N_WORK + m]
    o_old = W[N_WORK + m : N_WORK + 2 * m]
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
        clear = rho0 - norm(xb)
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
        if kin == _UNICYCLE:
            pt[0] = xb[0] + look * math.cos(theta[b])
            pt[1] = xb[1] + look * math.sin(theta[b])
        else:
            for a in range(n):
                pt[a] = xb[a]
        u = scratch[1]
        if ctrl == _FILTERED and clear < cp[2] * rho0:
            # safety filter: inside the layer the navigation-function law takes over, fully within half of it
            _robot_velocity(
                _NAVFN, cp, xb, pt, ob, orad, orad_s, tb, r_t, rho0, vr[b], ext[b], scratch, nbuf, nobs
            )
            w = min(1.0, 2.0 * (1.0 - clear / (cp[2] * rho0)))
            for a in range(n):
                u[a] = w * u[a] + (1.0 - w) * ext[b, a]
        else:
            _robot_velocity(
                ctrl, cp, xb, pt, ob, orad, orad_s, tb, r_t, rho0, vr[b], ext[b], scratch, nbuf, nobs
            )
        vlin = 0.0
        omega = 0.0
        if kin == _UNICYCLE:
            ct = math.cos(theta[b])
            st = math.sin(theta[b])
            vlin = u[0] * ct + u[1] * st
            omega = (-u[0] * st + u[1] * ct) / look
            vlin = min(vr[b], max(-vr[b], vlin))
            omega = min(wmax, max(-wmax, omega))
            speed = abs(vlin)
        else:
            speed = norm(u)
        # --- substep length: in the frame of each obstacle (moving on a straight line within the substep)
        # the robot moves along w_j = u - v_j; it may cover at most `eta` of the free path along w_j before
        # that obstacle's sphere, and of the free path along u before the boundary. Moving away from a surface
        # is not limited; closing in shrinks the substeps geometrically, so no substep crosses a surface.
        h = rem
        scale = 1.0
        if kin == _UNICYCLE:
            dirv[0] = vlin * math.cos(theta[b])
            dirv[1] = vlin * math.sin(theta[b])
        else:
            for a in range(n):
                dirv[a] = u[a]
        free = free_path_boundary(xb, dirv, rho0)
        if speed > 0 and eta * free / speed < h:
            h = eta * free / speed
        # accuracy: the feedback law is re-evaluated every half clearance, down to the scale it varies on
        # (the navigation function's repulsive layer, ~0.15/k thick; 1e-3 rho0 for the other laws)
        acc = max(clear, (1e-3 / cp[0] if ctrl == _NAVFN or ctrl == _FILTERED else 1e-3) * rho0)
        if speed > 0 and eta * acc / speed < h:
            h = eta * acc / speed
        for j in range(m):
            if speed > 0:  # the robot's own free path (static frame): bounds the slowed step below
                free = min(free, free_path_sphere(xb, dirv, speed, ob[j], orad[j]))
            w2 = 0.0
            for a in range(n):
                rel[a] = dirv[a] - ovel[b, j, a]
                w2 += rel[a] * rel[a]
            if w2 > 0:
                wn = math.sqrt(w2)
                fj = free_path_sphere(xb, rel, wn, ob[j], orad[j])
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
        if tmode != _T_STATIC and vt > 0:
            if tmode == _T_WAYPOINTS:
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
            ok = norm(newpos) <= rho0 - r_t - sep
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
            if not obstacle_ok(j, newpos, ob, orad, tb, r_t, rho0, sep):
                slide(j, newpos, ob, orad, tb, r_t, rho0, sep)
                if not obstacle_ok(j, newpos, ob, orad, tb, r_t, rho0, sep):
                    continue
            for a in range(n):
                ob[j, a] = newpos[a]
        # --- robot moves
        for a in range(n):
            x_old[a] = xb[a]
        if kin == _UNICYCLE:
            xb[0] += scale * vlin * math.cos(theta[b]) * h
            xb[1] += scale * vlin * math.sin(theta[b]) * h
            theta[b] += omega * h
        else:
            for a in range(n):
                xb[a] += scale * u[a] * h
        rem -= h
        # --- events: collision (continuous), then capture
        contact = CONTACT * rho0
        if scale < 1.0 and free < STALL * rho0:
            # out of substeps while the law drives into a surface a micron away: it has reached it
            outcome[b] = COLLISION
            hit[b] = nearest
        elif norm(xb) >= rho0 - contact:
            outcome[b] = COLLISION
            hit[b] = 0
        else:
            for j in range(m):
                for a in range(n):
                    rel[a] = x_old[a] - o_old[j, a]
                    drel[a] = (xb[a] - x_old[a]) - (ob[j, a] - o_old[j, a])
                dmin, _de = seg_min_dist(rel, drel, n)
                if dmin < orad[j] + contact:
                    outcome[b] = COLLISION
                    hit[b] = j + 1
                    break
        if outcome[b] == RUNNING:
            # capture: the robot's path relative to the target reaches the sphere (within tol)
            for a in range(n):
                rel[a] = x_old[a] - t_old[a]
                drel[a] = (xb[a] - x_old[a]) - (tb[a] - t_old[a])
            dmin, de = seg_min_dist(rel, drel, n)
            d0 = norm(rel)
            reached = (
                abs(de - r_t) <= tol or (d0 > r_t and dmin <= r_t + tol) or (d0 < r_t and de >= r_t - tol)
            )
            if reached:
                if cap_t[b] != cap_t[b]:  # first capture (NaN before): its time
                    cap_t[b] = t[b] + (dt - rem)
                if ends:
                    outcome[b] = CAPTURE
        if outcome[b] != RUNNING:
            break
    t[b] += dt - rem
    c_end = rho0 - norm(xb)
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
    if outcome[b] == COLLISION:
        phi_out[b] = 1.0
    else:
        lp, _lg = _eval_scaled(xb, ob, orad_s, tb, r_t, rho0, report_k, scratch, nbuf, nobs)
        phi_out[b] = math.exp(lp) if lp == lp else 1.0
    steps[b] += 1
    if outcome[b] == RUNNING and steps[b] >= horizon:
        outcome[b] = CAPTURE if cap_t[b] == cap_t[b] else TIMEOUT  # tracking mode: captured at some point


@numba.njit(cache=True, parallel=True)
def step_parallel(state, drive, motion, orad, fp, ip, cp, n_chunks):
    """One step of every world, ``n_chunks`` chunks of worlds in parallel threads (one work buffer each)."""
    x = state[0]
    B, n = x.shape
    m = orad.shape[0]
    orad_s = orad / fp[FP_RHO0]
    n_chunks = max(1, min(B, n_chunks))
    for c in numba.prange(n_chunks):
        W = np.empty((N_WORK + 2 * m, n))
        for b in range(c * B // n_chunks, (c + 1) * B // n_chunks):
            _step_world(b, state, drive, motion, orad, fp, ip, cp, W, orad_s)


@numba.njit(cache=True)
def step_serial(state, drive, motion, orad, fp, ip, cp):
    """One step of every world in this thread."""
    x = state[0]
    n = x.shape[1]
    m = orad.shape[0]
    orad_s = orad / fp[FP_RHO0]
    W = np.empty((N_WORK + 2 * m, n))
    for b in range(x.shape[0]):
        _step_world(b, state, drive, motion, orad, fp, ip, cp, W, orad_s)


@numba.njit(cache=True)
def clip_rows(v, scale, vmax, outcome, per, out):
    """``out[r] = scale * v[r]`` with its norm clipped to ``vmax[w]`` of its world ``w = r // per``; rows of
    finished worlds get 0. Returns -1, or the first row with a non-finite entry (then nothing is written)."""
    R, n = v.shape
    for r in range(R):
        for a in range(n):
            if not math.isfinite(v[r, a]):
                return r
    for r in range(R):
        if outcome[r // per] != RUNNING:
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
