"""The red team's look-ahead model: the navigation-function robot against obstacles on open-loop plans (numba).

A fast, approximate model of the game for search (exact forecasts are the simulator's): the robot follows its
saturated law ``u = -v_r grad phi / |grad phi|`` (navfn at a given k, full speed) in steps of ``dt`` shortened
near surfaces, without the simulator's clearance-bounded substeps; obstacle ``j`` moves at a constant velocity
for its first ``stop[j]`` s and stands still after, kept valid as the simulator keeps it
(:mod:`navgame.sim.geometry`). Units of rho0 (workspace radius 1). Used by the trap's receding-horizon search
(:class:`navgame.policies.trap.Trap`) and the falsification search (:mod:`navgame.policies.falsify`), whose
proposals the exact simulator then certifies.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navgame.core.navfn_kernels import eval_point
from navgame.sim import DEFAULT_K, BatchSim, RobotLaw
from navgame.sim.geometry import obstacle_ok, slide

__all__ = ["lookahead_score", "lookahead_plan", "score_plans", "model_k"]


def model_k(sim: BatchSim, k: float = 0.0) -> float:
    """The k of the modelled robot: ``k`` if given, else the simulator's navfn controller's, else
    :data:`navgame.sim.DEFAULT_K`."""
    if k:
        return float(k)
    ctrl = sim.controller
    if getattr(ctrl, "law", None) == RobotLaw.NAVFN and hasattr(ctrl, "k"):
        return float(ctrl.k)
    return DEFAULT_K


@numba.njit(cache=True)
def lookahead_score(x0, ob0, vel, stop, tc, orad, r_t, k, vr, T, dt, sep, wd, ob, x, dirbuf, newpos):
    """The robot's navfn law (full speed ``vr``) against obstacles at constant velocities ``vel`` (kept valid
    as the simulator does), obstacle ``j`` moving for the first ``stop[j]`` s and standing still after, for
    ``T`` s in all, in units of rho0 (workspace radius 1). Steps of ``dt``, shortened to half the robot's
    clearance over its speed (at least ``dt / 10``). Returns the capture time if the robot reaches the target
    sphere, else ``T + wd * (distance to the target surface)`` (``T + 2 wd`` if it is pinned against a
    surface): larger is better for the obstacles."""
    m, n = ob0.shape
    for j in range(m):
        for a in range(n):
            ob[j, a] = ob0[j, a]
    for a in range(n):
        x[a] = x0[a]
    t = 0.0
    it = 0
    while t < T and it < 50.0 * T / dt:
        it += 1
        xn = 0.0
        for a in range(n):
            xn += x[a] * x[a]
        clear = 1.0 - math.sqrt(xn)
        for j in range(m):
            d2 = 0.0
            for a in range(n):
                d2 += (x[a] - ob[j, a]) ** 2
            clear = min(clear, math.sqrt(d2) - orad[j])
        if clear <= 1e-4:
            return T + 2.0 * wd
        h = min(dt, T - t, max(0.5 * clear / vr, 0.1 * dt))
        _lp, lg = eval_point(x, ob, orad, tc, r_t, 1.0, k, dirbuf, 0)
        for j in range(m):
            hj = min(h, stop[j] - t)
            if hj <= 0.0:
                continue
            for a in range(n):
                newpos[a] = ob[j, a] + vel[j, a] * hj
            if not obstacle_ok(j, newpos, ob, orad, tc, r_t, 1.0, sep):
                slide(j, newpos, ob, orad, tc, r_t, 1.0, sep)
                if not obstacle_ok(j, newpos, ob, orad, tc, r_t, 1.0, sep):
                    continue
            for a in range(n):
                ob[j, a] = newpos[a]
        if lg == lg and lg > -math.inf:
            for a in range(n):
                x[a] -= vr * h * dirbuf[0, a]
        t += h
        d2 = 0.0
        for a in range(n):
            d2 += (x[a] - tc[a]) ** 2
        if math.sqrt(d2) <= r_t + 1e-3:
            return t
    d2 = 0.0
    for a in range(n):
        d2 += (x[a] - tc[a]) ** 2
    return T + wd * (math.sqrt(d2) - r_t)


@numba.njit(cache=True)
def lookahead_plan(
    robot, obst, target, active, orad, r_t, k, vr, vo, T, dt, sep, wd, priors, pstop, plan, stop, n_dirs, durs,
    sweeps, score,
):  # fmt: skip
    """For every active world (units of rho0): the best of the held ``plan`` (obstacle ``j`` moving for
    ``stop[b, j]`` s) and the ``priors`` (B, P, m, n) with their stop times ``pstop`` (B, P, m) by
    :func:`lookahead_score`, then ``sweeps`` rounds of coordinate ascent, each obstacle in turn trying ``n_dirs``
    headings at full speed ``vo`` for each duration of ``durs`` (s) and standing still. Writes ``plan``,
    ``stop`` and ``score`` in place."""
    B, m, n = obst.shape
    ob = np.empty((m, n))
    x = np.empty(n)
    dirbuf = np.empty((1, n))
    newpos = np.empty(n)
    trial = np.empty((m, n))
    tstop = np.empty(m)
    for b in range(B):
        if not active[b]:
            continue
        best = plan[b]
        bstop = stop[b]
        sb = lookahead_score(robot[b], obst[b], best, bstop, target[b], orad, r_t, k, vr[b], T, dt, sep, wd, ob, x, dirbuf, newpos)  # fmt: skip
        for p in range(priors.shape[1]):
            s = lookahead_score(robot[b], obst[b], priors[b, p], pstop[b, p], target[b], orad, r_t, k, vr[b], T, dt, sep, wd, ob, x, dirbuf, newpos)  # fmt: skip
            if s > sb + 1e-9:
                sb = s
                best[:, :] = priors[b, p]
                bstop[:] = pstop[b, p]
        for _ in range(sweeps):
            improved = False
            for j in range(m):
                trial[:, :] = best
                tstop[:] = bstop
                for c in range(n_dirs * durs.shape[0] + 1):
                    if c == n_dirs * durs.shape[0]:
                        trial[j, 0] = 0.0
                        trial[j, 1] = 0.0
                        tstop[j] = 0.0
                    else:
                        ang = 2.0 * math.pi * (c % n_dirs) / n_dirs
                        trial[j, 0] = vo[b] * math.cos(ang)
                        trial[j, 1] = vo[b] * math.sin(ang)
                        tstop[j] = durs[c // n_dirs]
                    s = lookahead_score(robot[b], obst[b], trial, tstop, target[b], orad, r_t, k, vr[b], T, dt, sep, wd, ob, x, dirbuf, newpos)  # fmt: skip
                    if s > sb + 1e-9:
                        sb = s
                        improved = True
                        best[j, 0] = trial[j, 0]
                        best[j, 1] = trial[j, 1]
                        bstop[j] = tstop[j]
            if not improved:
                break
        score[b] = sb


@numba.njit(cache=True)
def score_plans(x0, ob0, vel, stop, tc, orad, r_t, k, vr, T, dt, sep, wd):
    """:func:`lookahead_score` of K plans of one world: velocities ``vel`` (K, m, n) held for ``stop`` (K, m) s;
    returns (K,) scores (capture time, or ``T`` + ``wd`` x the final distance to the target surface)."""
    K = vel.shape[0]
    m, n = ob0.shape
    out = np.empty(K)
    ob = np.empty((m, n))
    x = np.empty(n)
    dirbuf = np.empty((1, n))
    newpos = np.empty(n)
    for c in range(K):
        out[c] = lookahead_score(
            x0, ob0, vel[c], stop[c], tc, orad, r_t, k, vr, T, dt, sep, wd, ob, x, dirbuf, newpos
        )
    return out
