"""The navigation function's numba kernels: the per-point maths in log space and the batch loops.

See :mod:`navgame.core.navfn` for the method and the Python entry points. :func:`eval_point` is the
single-point kernel other numba kernels call (the simulator's); :func:`eval_serial` and
:func:`eval_parallel` evaluate rows of points; all share the per-point code and give identical bits.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navgame.core.fastmath import JIT, exp_scalar, fexp, flog, log_scalar

__all__ = ["eval_point", "eval_one", "eval_serial", "eval_parallel", "PARALLEL_MIN"]

_JIT = JIT
PARALLEL_MIN = 4096
"""Batches at least this large run on numba's thread pool (``prange``); smaller ones serially."""

# beta is accumulated as a product, flushed into a log whenever it leaves [_SMALL, _BIG]; factors outside that
# range go to the log directly. One log per point instead of m + 1, and no over- or underflow for any m.
_BIG = 1e150
_SMALL = 1e-150
_TINY_GRAD = 1e-290  # below this phi * w * |g| may have lost digits to underflow: use exp(log |grad|)
_LOG_HUGE = 709.78  # exp overflows above log(1.797e308)


# ----------------------------------------------------------------------------- the per-point maths


@numba.njit(inline="always", **_JIT)
def _core(lb, a0, a1, a2, w0, w1, w2, r_t, k):
    """phi and its gradient at a point strictly inside the free space, without branches.

    ``lb = log beta``, ``a = x / beta_0 - sum_j (x - o_j) / beta_j`` (so ``grad log beta = -2 a``),
    ``w = x - x_T``. Returns ``(special, log_phi, log_grad_norm, phi, mag, direction (3))``;
    ``special`` flags the target sphere (``s = 0``) and a vanishing ``g``, where the caller overrides;
    ``mag = phi w |g|`` is ``|grad phi|`` unless it is below ``_TINY_GRAD``, where the caller takes
    ``exp(log_grad_norm)`` instead (vectorized code then pays that exp only in blocks that need it).
    """
    dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    s = (dt - r_t) * (dt + r_t)  # ||x - x_T||^2 - r_T^2 without cancelling near the sphere; J = s^2
    lj = 2.0 * flog(abs(s))
    # z = k log J - log beta; log phi = -softplus(-z) / k; w = beta / (J^k + beta) = sigmoid(-z)
    z = k * lj - lb
    e = fexp(-abs(z))
    u = 1.0 + e
    lu = flog(u)
    q = e / (u - 1.0)
    l1 = e if u == 1.0 else lu * q  # log1p(e), Kahan's way (within a few ulps)
    pos = z > 0.0
    sp_neg = l1 + (0.0 if pos else -z)  # softplus(-z)
    sp_pos = l1 + (z if pos else 0.0)  # softplus(z)
    wt = (e if pos else 1.0) / u
    ik = 1.0 / k  # loop invariant in the vectorized loop
    lphi = -sp_neg * ik
    ph = fexp(lphi)
    # g = grad log J - grad log beta / k = 4 (x - x_T) / s + (2 / k) a; grad phi = phi w g
    c = 2.0 * ik
    t = 4.0 / s
    g0 = t * w0 + c * a0
    g1 = t * w1 + c * a1
    g2 = t * w2 + c * a2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    lg = lphi - sp_pos + flog(gn)
    inv = 1.0 / gn
    d0 = g0 * inv
    d1 = g1 * inv
    d2 = g2 * inv
    mag = ph * wt * gn  # <= |g|: never overflows
    special = (s == 0.0) | (gn == 0.0) | (s != s)
    return special, lphi, lg, ph, mag, d0, d1, d2


@numba.njit(**_JIT)
def _core_s(lb, a0, a1, a2, w0, w1, w2, r_t, k):
    """:func:`_core` as a function of its own, for the scalar paths (same operations, same bits)."""
    return _core(lb, a0, a1, a2, w0, w1, w2, r_t, k)


# Inlining at numba's IR level (``inline="always"``) copies and retypes the callee at every call site, which
# is slow to compile: it is kept to where it matters, the vectorized loop of ``_rows_block`` and the
# helpers that take arrays (so that their reference counting can be pruned); the scalar paths call the
# ``_s`` functions above, compiled once.


@numba.njit(inline="always", **_JIT)
def _beta(x0, x1, x2, three, oc, io, orad, rho0):
    """The obstacle part of one point, in a single pass over the obstacles of world ``io`` of ``oc``.

    Returns ``(ok, zero, log_beta, a0, a1, a2, u0, u1, u2)``: ``ok`` False outside the closed free space;
    ``zero`` which ``beta_i`` vanishes (-1 none, 0 the workspace boundary, ``j + 1`` obstacle ``j``);
    ``log_beta`` is ``log beta`` (``log beta_bar_i`` when ``beta_i = 0``), accumulated as a product
    flushed into the log whenever it leaves ``(_SMALL, _BIG)`` (one log per point for any sane world, no
    over- or underflow for any); ``a = x / beta_0 - sum_j (x - o_j) / beta_j``; ``u`` is
    ``-grad beta_i / 2`` for the vanishing ``beta_i`` (unused otherwise).

    Written with one exit (no early return, no ``break``) on purpose: numba's reference-count pruning
    then removes the incref/decref of ``oc`` and ``orad`` around this inlined call, which otherwise cost
    two atomic operations each per point (about half the kernel's time, more under ``prange``).
    """
    xn = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    b0 = (rho0 - xn) * (rho0 + xn)
    ok = b0 >= 0.0
    zero = -1
    lb = 0.0
    prod = 1.0
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    if b0 > 0.0:
        inv = 1.0 / b0
        a0 = x0 * inv
        a1 = x1 * inv
        a2 = x2 * inv
        if _SMALL < b0 < _BIG:
            prod = b0
        else:
            lb = log_scalar(b0)
    elif ok:
        zero = 0
    for j in range(orad.shape[0]):
        v0 = x0 - oc[io, j, 0]
        v1 = x1 - oc[io, j, 1]
        v2 = (x2 - oc[io, j, 2]) if three else 0.0
        d = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        rj = orad[j]
        bj = (d - rj) * (d + rj)  # ||x - o_j||^2 - rho_j^2 without cancelling near the sphere
        if bj > 0.0:
            inv = 1.0 / bj
            a0 -= v0 * inv
            a1 -= v1 * inv
            a2 -= v2 * inv
            if _SMALL < bj < _BIG:
                prod *= bj
                if not (_SMALL < prod < _BIG):
                    lb += log_scalar(prod)
                    prod = 1.0
            else:
                lb += log_scalar(bj)
        elif bj == 0.0:
            zero = j + 1
        else:  # inside obstacle j (or NaN)
            ok = False
    lb += log_scalar(prod)
    u0 = x0  # -grad beta_0 / 2 = x
    u1 = x1
    u2 = x2
    if zero > 0:
        u0 = oc[io, zero - 1, 0] - x0  # -grad beta_j / 2 = -(x - o_j)
        u1 = oc[io, zero - 1, 1] - x1
        u2 = (oc[io, zero - 1, 2] - x2) if three else 0.0
    return ok, zero, lb, a0, a1, a2, u0, u1, u2


@numba.njit(inline="always", **_JIT)
def _finish(ok, zero, lb, a0, a1, a2, u0, u1, u2, w0, w1, w2, r_t, k):
    """phi and its gradient from :func:`_beta`'s output and ``w = x - x_T``, every case; scalars only.

    Returns ``(log_phi, log_grad_norm, phi, grad phi (3 components), direction (3 components))``.
    """
    if not ok:
        nan = math.nan
        return nan, nan, nan, nan, nan, nan, nan, nan, nan
    if zero >= 0:
        dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        lj = 2.0 * log_scalar(abs((dt - r_t) * (dt + r_t)))
        # On the free-space boundary: phi = 1 and grad phi = -grad(beta) / (k J^k) with
        # grad(beta) = beta_bar_i grad(beta_i) = -2 beta_bar_i u (lb holds log beta_bar_i here).
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        lg = lb + log_scalar(2.0 * un) - log_scalar(k) - k * lj
        inv = 1.0 / un
        d0 = u0 * inv
        d1 = u1 * inv
        d2 = u2 * inv
        if lg < _LOG_HUGE:
            mag = exp_scalar(lg)
            return 0.0, lg, 1.0, mag * d0, mag * d1, mag * d2, d0, d1, d2
        # |grad phi| beyond float64 (small worlds at large k): +-inf along the direction, 0 where it is 0
        big = math.inf
        gr0 = math.copysign(big, d0) if d0 != 0.0 else 0.0
        gr1 = math.copysign(big, d1) if d1 != 0.0 else 0.0
        gr2 = math.copysign(big, d2) if d2 != 0.0 else 0.0
        return 0.0, lg, 1.0, gr0, gr1, gr2, d0, d1, d2
    special, lphi, lg, ph, mag, d0, d1, d2 = _core_s(lb, a0, a1, a2, w0, w1, w2, r_t, k)
    if not (mag > _TINY_GRAD):  # the product underflowed: from the exact logarithm instead
        mag = exp_scalar(lg)
    if special:
        dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if (dt - r_t) * (dt + r_t) == 0.0:  # on the target sphere: phi = 0, no gradient (Proposition 1)
            return -math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        return lphi, -math.inf, ph, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # a critical point, hit exactly
    return lphi, lg, ph, mag * d0, mag * d1, mag * d2, d0, d1, d2


@numba.njit(inline="always", **_JIT)
def _point(x0, x1, x2, three, oc, io, orad, t0, t1, t2, r_t, rho0, k):
    """Every case of one point: ``(log_phi, log_grad_norm, phi, grad (3), direction (3))``."""
    ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc, io, orad, rho0)
    return _finish(ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - t0, x1 - t1, x2 - t2, r_t, k)


# ----------------------------------------------------------------------------- kernels


@numba.njit(**_JIT)
def eval_point(x, oc, orad, tc, r_t, rho0, k, out_dir, p):
    """Numba-level entry point for other kernels: point ``x`` (n,), world ``oc`` (m, n), ``tc`` (n,).

    Writes the gradient's direction into ``out_dir[p]`` and returns ``(log_phi, log_grad_norm)``. No checks.
    """
    three = x.shape[0] == 3
    x2 = x[2] if three else 0.0
    t2 = tc[2] if three else 0.0
    lp, lg, _ph, _g0, _g1, _g2, d0, d1, d2 = _point(
        x[0], x[1], x2, three, oc[None], 0, orad, tc[0], tc[1], t2, r_t, rho0, k
    )
    out_dir[p, 0] = d0
    out_dir[p, 1] = d1
    if three:
        out_dir[p, 2] = d2
    return lp, lg


@numba.njit(**_JIT)
def eval_one(x, oc, orad, tc, r_t, rho0, k, buf):
    """One point, one world; ``buf`` (2n + 3,) gets grad, direction, phi, log phi, log |grad|."""
    n = x.shape[0]
    three = n == 3
    x2 = x[2] if three else 0.0
    t2 = tc[2] if three else 0.0
    lp, lg, ph, g0, g1, g2, d0, d1, d2 = _point(
        x[0], x[1], x2, three, oc[None], 0, orad, tc[0], tc[1], t2, r_t, rho0, k
    )
    buf[0] = g0
    buf[1] = g1
    buf[n] = d0
    buf[n + 1] = d1
    if three:
        buf[2] = g2
        buf[5] = d2
    buf[2 * n] = ph
    buf[2 * n + 1] = lp
    buf[2 * n + 2] = lg


_BLOCK = 256
"""Points per block of the batch kernels (their scratch, 17 x 256 doubles = 34 KiB, stays in L1)."""


@numba.njit(**_JIT)
def _rows_scalar(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st, sel):
    """Points ``lo <= p < hi`` (those with ``sel[p - lo]`` False, or all if ``sel`` is empty) one at a time."""
    three = x.shape[1] == 3
    for p in range(lo, hi):
        if sel.shape[0] and sel[p - lo]:
            continue
        ix = p * sx
        it = p * st
        x2 = x[ix, 2] if three else 0.0
        t2 = tc[it, 2] if three else 0.0
        lp, lg, ph, g0, g1, g2, d0, d1, d2 = _point(
            x[ix, 0], x[ix, 1], x2, three, oc, p * so, orad, tc[it, 0], tc[it, 1], t2, r_t, rho0, k
        )
        o_phi[p] = ph
        o_lphi[p] = lp
        o_lg[p] = lg
        o_grad[p, 0] = g0
        o_grad[p, 1] = g1
        o_dir[p, 0] = d0
        o_dir[p, 1] = d1
        if three:
            o_grad[p, 2] = g2
            o_dir[p, 2] = d2


@numba.njit(**_JIT)
def _rows_block(
    x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st, X, A, V, R, prod, good,
):  # fmt: skip
    """Points ``lo <= p < hi`` (at most ``_BLOCK``) as structure-of-arrays loops that LLVM vectorizes.

    The common case (strictly inside the free space, every factor of beta in ``(_SMALL, _BIG)``) is done
    for all points with :func:`_core`; the rest (boundary, target sphere, outside, extreme ranges) is
    redone one point at a time by :func:`_rows_scalar`. Both use the same operations in the same order,
    so a point gets the same bits whichever path it takes.
    """
    n = x.shape[1]
    L = hi - lo
    for a in range(n):
        for i in range(L):
            X[a, i] = x[(lo + i) * sx, a]
    if n == 2:
        for i in range(L):
            X[2, i] = 0.0
            V[2, i] = 0.0
    for i in range(L):
        x0 = X[0, i]
        x1 = X[1, i]
        x2 = X[2, i]
        xn = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        b0 = (rho0 - xn) * (rho0 + xn)
        inv = 1.0 / b0
        A[0, i] = x0 * inv
        A[1, i] = x1 * inv
        A[2, i] = x2 * inv
        prod[i] = b0
        good[i] = (b0 > _SMALL) & (b0 < _BIG)
    for j in range(orad.shape[0]):
        rj = orad[j]
        for a in range(n):
            for i in range(L):
                V[a, i] = X[a, i] - oc[(lo + i) * so, j, a]
        for i in range(L):
            v0 = V[0, i]
            v1 = V[1, i]
            v2 = V[2, i]
            d = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            bj = (d - rj) * (d + rj)
            inv = 1.0 / bj
            A[0, i] -= v0 * inv
            A[1, i] -= v1 * inv
            A[2, i] -= v2 * inv
            pr = prod[i] * bj
            prod[i] = pr
            good[i] &= (bj > _SMALL) & (bj < _BIG) & (pr > _SMALL) & (pr < _BIG)
    for a in range(n):
        for i in range(L):
            V[a, i] = X[a, i] - tc[(lo + i) * st, a]
    ntiny = 0
    for i in range(L):  # results go to scratch first: with ten output arrays LLVM would not vectorize
        special, lp, lg, ph, mag, d0, d1, d2 = _core(
            0.0 + flog(prod[i]), A[0, i], A[1, i], A[2, i], V[0, i], V[1, i], V[2, i], r_t, k
        )
        R[0, i] = ph
        R[1, i] = lp
        R[2, i] = lg
        R[3, i] = mag
        R[4, i] = d0
        R[5, i] = d1
        R[6, i] = d2
        good[i] = good[i] & (not special)
        ntiny += not (mag > _TINY_GRAD)
    if ntiny:  # underflowing products: |grad phi| = exp(log |grad phi|) there, as in _finish
        for i in range(L):
            mag = R[3, i]
            mag2 = fexp(R[2, i])
            R[3, i] = mag if mag > _TINY_GRAD else mag2
    for i in range(L):
        p = lo + i
        mag = R[3, i]
        o_phi[p] = R[0, i]
        o_lphi[p] = R[1, i]
        o_lg[p] = R[2, i]
        o_grad[p, 0] = mag * R[4, i]
        o_grad[p, 1] = mag * R[5, i]
        o_dir[p, 0] = R[4, i]
        o_dir[p, 1] = R[5, i]
    if n == 3:
        for i in range(L):
            p = lo + i
            o_grad[p, 2] = R[3, i] * R[6, i]
            o_dir[p, 2] = R[6, i]
    nbad = 0
    for i in range(L):
        nbad += not good[i]
    if nbad:
        _rows_scalar(
            x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st, good
        )


@numba.njit(**_JIT)
def eval_serial(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):
    # a leading axis of length 1 is shared by every point (x, obstacle centers, target centers independently)
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    P = o_phi.shape[0]
    if P < 16:
        _rows_scalar(
            x,
            oc,
            orad,
            tc,
            r_t,
            rho0,
            k,
            o_phi,
            o_lphi,
            o_grad,
            o_dir,
            o_lg,
            0,
            P,
            sx,
            so,
            st,
            np.empty(0, np.bool_),
        )
        return
    X = np.empty((3, _BLOCK))
    A = np.empty((3, _BLOCK))
    V = np.empty((3, _BLOCK))
    R = np.empty((7, _BLOCK))
    prod = np.empty(_BLOCK)
    good = np.empty(_BLOCK, np.bool_)
    for lo in range(0, P, _BLOCK):
        hi = min(lo + _BLOCK, P)
        _rows_block(
            x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st, X, A, V, R, prod,
            good,
        )  # fmt: skip


@numba.njit(parallel=True, **_JIT)
def eval_parallel(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    P = o_phi.shape[0]
    for b in numba.prange((P + _BLOCK - 1) // _BLOCK):
        lo = b * _BLOCK
        hi = min(lo + _BLOCK, P)
        _rows_block(
            x,
            oc,
            orad,
            tc,
            r_t,
            rho0,
            k,
            o_phi,
            o_lphi,
            o_grad,
            o_dir,
            o_lg,
            lo,
            hi,
            sx,
            so,
            st,
            np.empty((3, _BLOCK)),
            np.empty((3, _BLOCK)),
            np.empty((3, _BLOCK)),
            np.empty((7, _BLOCK)),
            np.empty(_BLOCK),
            np.empty(_BLOCK, np.bool_),
        )
