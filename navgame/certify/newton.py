r"""The numba kernels of the critical-point search: ``grad L``, ``hess L`` and damped Newton on ``grad L = 0``.

``L = log J - log(beta) / k`` with ``J = (||x - x_T||^2 - r_T^2)^2`` and ``beta`` the product of the obstacle
functions (as in :mod:`navgame.core.navfn`).  ``grad L`` has the direction of ``grad phi``, so its zeros off
the target sphere are the critical points of ``phi``.  The kernels take the world as plain arrays and one
``1/k`` per start, so every start at every ``k`` runs in one call; :mod:`navgame.certify.critical_points`
runs them and classifies what they find.

=================  ==========================================================================================
function           what it returns
=================  ==========================================================================================
:func:`grad_L`     ``grad L`` at points, through the kernel's own code (NaN outside the open free space)
:func:`hess_L`     ``hess L`` at free-space points, through the kernel's own code
:func:`newton`     damped Newton on ``grad L = 0`` from each start (one ``k`` per start): points, converged
=================  ==========================================================================================
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core.world import SphereWorld

__all__ = ["grad_L", "hess_L", "newton"]

FloatArray = NDArray[np.float64]


@numba.njit(cache=True)
def _norms(x, tc):
    """``(||x||, ||x - x_T||)`` at one point."""
    xx = 0.0
    dt2 = 0.0
    for a in range(x.shape[0]):
        xx += x[a] * x[a]
        v = x[a] - tc[a]
        dt2 += v * v
    return math.sqrt(xx), math.sqrt(dt2)


@numba.njit(cache=True)
def _obstacle_distance(x, oc, j):
    """``||x - o_j||`` at one point."""
    d2 = 0.0
    for a in range(x.shape[0]):
        v = x[a] - oc[j, a]
        d2 += v * v
    return math.sqrt(d2)


@numba.njit(cache=True)
def _g_at(x, ki, oc, orad, tc, r_t, rho0, g):
    """``g = grad L`` at one point into ``g``; returns ``(||g||, scale, free)`` (``free``: open free space off
    the target sphere; ``scale``: the sum of the terms' magnitudes)."""
    n = x.shape[0]
    xn, dt = _norms(x, tc)
    if not (xn < rho0) or not (abs(dt - r_t) > 1e-12 * rho0):
        return math.inf, math.inf, False
    b0 = (rho0 - xn) * (rho0 + xn)
    s = (dt - r_t) * (dt + r_t)
    for a in range(n):
        g[a] = 4.0 * (x[a] - tc[a]) / s + 2.0 * ki * x[a] / b0
    scale = 4.0 * dt / abs(s) + 2.0 * ki * xn / b0
    for j in range(orad.shape[0]):
        d = _obstacle_distance(x, oc, j)
        if not (d > orad[j]):
            return math.inf, math.inf, False
        bj = (d - orad[j]) * (d + orad[j])
        for a in range(n):
            g[a] -= 2.0 * ki * (x[a] - oc[j, a]) / bj
        scale += 2.0 * ki * d / bj
    gn = 0.0
    for a in range(n):
        gn += g[a] * g[a]
    return math.sqrt(gn), scale, True


@numba.njit(cache=True)
def _h_at(x, ki, oc, orad, tc, r_t, rho0, H):
    """Hessian of ``L`` (the Jacobian of ``g``) at one free-space point into ``H``."""
    n = x.shape[0]
    xn, dt = _norms(x, tc)
    b0 = (rho0 - xn) * (rho0 + xn)
    s = (dt - r_t) * (dt + r_t)
    for a in range(n):
        for b in range(n):
            e = 1.0 if a == b else 0.0
            H[a, b] = (
                4.0 * e / s
                - 8.0 * (x[a] - tc[a]) * (x[b] - tc[b]) / (s * s)
                + ki * (2.0 * e / b0 + 4.0 * x[a] * x[b] / (b0 * b0))
            )
    for j in range(orad.shape[0]):
        d = _obstacle_distance(x, oc, j)
        bj = (d - orad[j]) * (d + orad[j])
        for a in range(n):
            for b in range(n):
                e = 1.0 if a == b else 0.0
                H[a, b] -= ki * (2.0 * e / bj - 4.0 * (x[a] - oc[j, a]) * (x[b] - oc[j, b]) / (bj * bj))


@numba.njit(cache=True)
def _solve(H, rhs, out, work):
    """``out = H^-1 rhs`` by Gaussian elimination with partial pivoting; False if ``H`` is numerically singular."""
    n = rhs.shape[0]
    hmax = 0.0
    for a in range(n):
        for b in range(n):
            work[a, b] = H[a, b]
            hmax = max(hmax, abs(H[a, b]))
        work[a, n] = rhs[a]
    if not (hmax > 0.0) or not math.isfinite(hmax):
        return False
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(work[r, c]) > abs(work[piv, c]):
                piv = r
        if abs(work[piv, c]) <= 1e-14 * hmax:
            return False
        if piv != c:
            for b in range(n + 1):
                tmp = work[c, b]
                work[c, b] = work[piv, b]
                work[piv, b] = tmp
        for r in range(c + 1, n):
            f = work[r, c] / work[c, c]
            for b in range(c, n + 1):
                work[r, b] -= f * work[c, b]
    for c in range(n - 1, -1, -1):
        acc = work[c, n]
        for b in range(c + 1, n):
            acc -= work[c, b] * out[b]
        out[c] = acc / work[c, c]
    return True


@numba.njit(cache=True)
def _newton_kernel(X, kinv, oc, orad, tc, r_t, rho0, max_iter, rtol, out_x, out_conv):
    n = X.shape[1]
    max_step = 0.2 * rho0
    x = np.empty(n)
    xt = np.empty(n)
    g = np.empty(n)
    gt = np.empty(n)
    dx = np.empty(n)
    rhs = np.empty(n)
    hd = np.empty(n)
    H = np.empty((n, n))
    work = np.empty((n, n + 1))
    for p in range(X.shape[0]):
        ki = kinv[p]
        for a in range(n):
            x[a] = X[p, a]
        gn, sc, free = _g_at(x, ki, oc, orad, tc, r_t, rho0, g)
        conv = free and gn <= rtol * sc
        it = 0
        while free and not conv and it < max_iter:
            it += 1
            _h_at(x, ki, oc, orad, tc, r_t, rho0, H)
            moved = False
            for attempt in range(2):
                if attempt == 0:  # Newton step
                    for a in range(n):
                        rhs[a] = -g[a]
                    if not _solve(H, rhs, dx, work):
                        continue
                else:  # Cauchy step of the linear model along d = -H g (descent on ||g||^2)
                    for a in range(n):
                        acc = 0.0
                        for b in range(n):
                            acc -= H[a, b] * g[b]
                        rhs[a] = acc
                    num = 0.0
                    den = 0.0
                    for a in range(n):
                        acc = 0.0
                        for b in range(n):
                            acc += H[a, b] * rhs[b]
                        hd[a] = acc
                        num -= g[a] * acc
                        den += acc * acc
                    if not (den > 0.0):
                        continue
                    for a in range(n):
                        dx[a] = num / den * rhs[a]
                norm = 0.0
                for a in range(n):
                    norm += dx[a] * dx[a]
                norm = math.sqrt(norm)
                if not math.isfinite(norm) or norm == 0.0:
                    continue
                t = min(1.0, max_step / norm)
                for _ in range(12):
                    for a in range(n):
                        xt[a] = x[a] + t * dx[a]
                    gnt, sct, ok = _g_at(xt, ki, oc, orad, tc, r_t, rho0, gt)
                    if ok and gnt < gn:
                        for a in range(n):
                            x[a] = xt[a]
                            g[a] = gt[a]
                        gn = gnt
                        sc = sct
                        moved = True
                        break
                    t *= 0.5
                if moved:
                    break
            if not moved:
                break
            conv = gn <= rtol * sc
        for a in range(n):
            out_x[p, a] = x[a]
        out_conv[p] = conv


def _world_args(world: SphereWorld) -> tuple[FloatArray, FloatArray, FloatArray, float, float]:
    """The kernels' world arguments: fresh writable C-contiguous float64 arrays (one numba specialisation)."""
    oc = np.array(world.obstacle_centers, dtype=np.float64, order="C").reshape(world.m, world.n)
    orad = np.array(world.obstacle_radii, dtype=np.float64, order="C")
    tc = np.array(world.target_center, dtype=np.float64, order="C").reshape(world.n)
    return oc, orad, tc, float(world.target_radius), float(world.rho0)


def grad_L(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """``grad L = grad(log J - log(beta)/k)`` at points ``x``, computed by the kernel the search uses.

    :param world: one unbatched sphere world
    :param x: points, shape ``(N, n)`` (or ``(n,)``)
    :param k: the tuning parameter
    :return: shape ``(N, n)``; NaN rows outside the open free space (or on the target sphere)
    """
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, world.n)
    out = np.full(x.shape, np.nan)
    g = np.empty(world.n)
    wa = _world_args(world)
    for p in range(x.shape[0]):
        _, _, ok = _g_at(
            x[p],
            1.0 / k,
            *wa,
            g,
        )
        if ok:
            out[p] = g
    return out


def hess_L(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """``hess L`` (the Jacobian of :func:`grad_L`) at free-space points ``x``, computed by the search's kernel.

    :param world: one unbatched sphere world
    :param x: points in the open free space, shape ``(N, n)`` (or ``(n,)``); elsewhere the values mean nothing
    :param k: the tuning parameter
    :return: shape ``(N, n, n)``
    """
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, world.n)
    out = np.empty((x.shape[0], world.n, world.n))
    wa = _world_args(world)
    for p in range(x.shape[0]):
        _h_at(
            x[p],
            1.0 / k,
            *wa,
            out[p],
        )
    return out


def newton(
    world: SphereWorld, x0: FloatArray, kinv: FloatArray, max_iter: int = 60, rtol: float = 1e-11
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Damped Newton on ``g = grad L`` from each start ``x0`` (shape ``(P, n)``), with ``kinv`` (shape
    ``(P,)``) the ``1/k`` of each start; returns the final points and the converged mask.

    The Newton step uses the analytic Jacobian ``hess L``, so saddles and maxima are found as well as minima.
    Steps (at most ``0.2 rho0``) are halved, up to 12 times, until ``||g||`` decreases and the point stays in
    the free space; where no Newton step does, the Cauchy step of the linear model along ``-hess L g``
    (descent on ``||g||^2``) is tried; a start with neither stops.  Converged: ``||g||`` at most ``rtol``
    times the sum of its terms' magnitudes.
    """
    x0 = np.array(x0, dtype=np.float64, order="C")
    out_x = np.empty_like(x0)
    out_conv = np.zeros(x0.shape[0], dtype=np.bool_)
    _newton_kernel(
        x0,
        np.array(kinv, dtype=np.float64, order="C"),
        *_world_args(world),
        int(max_iter),
        float(rtol),
        out_x,
        out_conv,
    )
    return out_x, out_conv
