"""Geometry kernels of the simulator (numba): norms, free paths to spheres, segment distances, and keeping
an obstacle valid (Assumption 2) by sliding it out of whatever it would come too close to."""

from __future__ import annotations

import math

import numba

__all__ = ["norm", "obstacle_ok", "slide", "free_path_boundary", "free_path_sphere", "seg_min_dist"]


@numba.njit(cache=True, inline="always")
def norm(v):
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    return math.sqrt(s)


@numba.njit(cache=True)
def obstacle_ok(j, pos, obst, orad, target, r_t, rho0, sep):
    """Is obstacle j valid at ``pos`` against the boundary, the target and the other obstacles?"""
    if norm(pos) > rho0 - orad[j] - sep:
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
def slide(j, pos, obst, orad, target, r_t, rho0, sep):
    """Project ``pos`` out of every sphere obstacle j is too close to (in place), a few sweeps."""
    n = pos.shape[0]
    pad = 1e-9 * rho0
    for _ in range(3):
        nrm = norm(pos)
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
def free_path_boundary(x, d, rho0):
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
def free_path_sphere(x, w, wn, center, radius):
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
def seg_min_dist(p0, dp, n):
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
