r"""The time-varying sphere-world navigation function, eq. (1) of the paper, exact at any k.

.. math::

    \varphi = \frac{J}{(J^k + \beta)^{1/k}},\qquad
    J = (\|x - x_T\|^2 - r_T^2)^2,\qquad
    \beta = (\rho_0^2 - \|x\|^2)\prod_j (\|x - o_j\|^2 - \rho_j^2).

For the k that Table 2 certifies (hundreds to many thousands) ``J**k`` over- or underflows float64, so
everything is computed from logarithms. With ``z = k log J - log beta``

* ``log phi = -softplus(-z) / k``  (``phi = sigmoid(z) ** (1/k)``),
* ``grad phi = phi * w * g`` with ``w = beta / (J^k + beta) = sigmoid(-z)`` and
  ``g = grad log J - grad log beta / k``; ``g`` is ``(1/k) grad log(J^k / beta)``, so the critical points of
  ``phi`` off the target sphere are exactly the zeros of ``g`` (the paper's ``phi_hat = J^k/beta`` trick).

The magnitude ``phi * w * |g|`` leaves float64's range on the plateaus at large k (``1e-16000`` is common),
so :func:`evaluate` returns the gradient's *direction* and its *log-magnitude* exactly, and ``grad`` only
as far as float64 can hold it (0 below ~1e-308; +-inf along the direction above ~1e308, which happens only
on the free-space boundary of small worlds at large k, where ``|grad phi| = |grad beta| / (k J^k)``).

Domain: the closed free space (workspace ball minus open obstacles; the target ball is free space).
There every output is finite (but for that overflow of ``grad``, and ``log phi = log |grad phi| = -inf``
on the target sphere): ``phi = 0`` on the target sphere (gradient 0, direction 0), ``phi = 1`` on
the free-space boundary (gradient ``-grad beta / (k J^k)``, nonzero, pointing out of the free space).
Outside the closed free space every output is NaN.

Entry points: :func:`evaluate` (a :class:`~navgame.core.world.SphereWorld`, any broadcastable ``x``; a
single point costs a couple of microseconds), :func:`evaluate_batch` (the low-level one for hot loops:
raw arrays, one point per world, no validation, optional preallocated outputs) and, for other numba
kernels, ``eval_point``. All three run the same per-point code and give identical bits; each point
is independent of the others (serial and ``prange`` results agree exactly).

Shapes: ``x`` has shape ``(..., n)`` and broadcasts against the world's batch: ``x`` of shape ``(B, n)`` with
a world of batch ``(B,)`` evaluates one point per world; ``(P, 1, n)`` evaluates ``P`` points in each of
``B`` worlds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import ArrayLike, NDArray

from navgame.core.world import SphereWorld

__all__ = [
    "NavEval",
    "evaluate",
    "evaluate_batch",
    "phi",
    "log_phi",
    "grad_phi",
    "hess_phi",
    "hess_log_phihat",
]

FloatArray = NDArray[np.float64]
_PARALLEL_MIN = 4096
"""Batches at least this large run on numba's thread pool (``prange``); smaller ones serially."""

# beta is accumulated as a product, flushed into a log whenever it leaves [_SMALL, _BIG]; factors outside that
# range go to the log directly. One log per point instead of m + 1, and no over- or underflow for any m.
_BIG = 1e150
_SMALL = 1e-150
_TINY_GRAD = 1e-290  # below this phi * w * |g| may have lost digits to underflow: use exp(log |grad|)
_LOG_HUGE = 709.78  # exp overflows above log(1.797e308)

_F64 = np.dtype(np.float64)
_new_eval = tuple.__new__  # NavEval(...) without the NamedTuple's Python-level __new__

_JIT = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}


class NavEval(NamedTuple):
    """Everything the controller and the benchmark need from one evaluation."""

    phi: FloatArray
    """phi(x), shape ``(...)``, in [0, 1]."""
    log_phi: FloatArray
    """log phi(x); ``-inf`` on the target sphere."""
    grad: FloatArray
    """grad phi, shape ``(..., n)``; underflows to 0 where its magnitude is below ~1e-308 (plateaus at large
    k) and is +-inf along ``direction`` where it exceeds ~1e308 (the free-space boundary of tiny worlds)."""
    direction: FloatArray
    """Unit vector along grad phi, shape ``(..., n)``; 0 where the gradient vanishes (target sphere)."""
    log_grad_norm: FloatArray
    """log ||grad phi||, exact where ``grad`` underflows; ``-inf`` where the gradient vanishes."""


# ----------------------------------------------------------------------------- exp and log for numba
#
# libm's exp and log are opaque calls that LLVM cannot vectorize (numba has no SVML here), and the kernel
# needs seven of them per point. These are fdlibm's algorithms (e_exp.c, e_log.c; errors below 1 ulp),
# written without branches so that the block kernel's loops vectorize. Every path of this module
# (single point, batch, numba entry point) uses them, so all paths agree bit for bit.


@intrinsic
def _f2i(typingctx, x):  # type: ignore[no-untyped-def]
    """The bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _i2f(typingctx, x):  # type: ignore[no-untyped-def]
    """The float64 with the bits of an int64."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_E1 = 1.66666666666666019037e-01
_E2 = -2.77777777770155933842e-03
_E3 = 6.61375632143793436117e-05
_E4 = -1.65339022054652515390e-06
_E5 = 4.13813679705723846039e-08
_L1 = 6.666666666666735130e-01
_L2 = 3.999999999940941908e-01
_L3 = 2.857142874366239149e-01
_L4 = 2.222219843214978396e-01
_L5 = 1.818357216161805012e-01
_L6 = 1.531383769920937332e-01
_L7 = 1.479819860511658591e-01


@numba.njit(inline="always", **_JIT)
def _exp(x):  # type: ignore[no-untyped-def]
    """exp(x) to within 1 ulp (fdlibm): x = k ln2 + r, |r| <= ln2 / 2, exp(r) rational; no branches."""
    xc = min(max(x, -1100.0), 710.0)
    kf = math.floor(xc * _INV_LN2 + 0.5)
    hi = xc - kf * _LN2_HI
    lo = kf * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_E1 + t * (_E2 + t * (_E3 + t * (_E4 + t * _E5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    k = np.int64(kf)
    k1 = k >> 1  # 2^k in two factors: exact for normal results, one rounding for subnormal ones
    y = y * _i2f((k1 + 1023) << 52) * _i2f((k - k1 + 1023) << 52)
    y = math.inf if x > 709.782712893384 else y
    y = 0.0 if x < -745.2 else y
    return x if x != x else y


@numba.njit(inline="always", **_JIT)
def _log(x):  # type: ignore[no-untyped-def]
    """log(x) to within 1 ulp (fdlibm): x = 2^k (1 + f), sqrt(2)/2 <= 1 + f < sqrt(2); no branches."""
    sub = x < 2.2250738585072014e-308
    u = _f2i(x * 18014398509481984.0 if sub else x)  # subnormals: scale by 2^54 first
    hx = (u >> 32) + (0x3FF00000 - 0x3FE6A09E)
    k = (hx >> 20) - (0x3FF + 54 if sub else 0x3FF)
    hx = (hx & 0x000FFFFF) + 0x3FE6A09E
    f = _i2f((hx << 32) | (u & 0xFFFFFFFF)) - 1.0
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    R = z * (_L1 + w * (_L3 + w * (_L5 + w * _L7))) + w * (_L2 + w * (_L4 + w * _L6))
    dk = float(k)
    y = s * (hfsq + R) + dk * _LN2_LO - hfsq + f + dk * _LN2_HI
    y = -math.inf if x == 0.0 else y
    y = math.inf if x == math.inf else y
    return y if x >= 0.0 else math.nan


# ----------------------------------------------------------------------------- the per-point maths


@numba.njit(inline="always", **_JIT)
def _core(lb, a0, a1, a2, w0, w1, w2, r_t, k):  # type: ignore[no-untyped-def]
    """phi and its gradient at a point strictly inside the free space, without branches.

    ``lb = log beta``, ``a = x / beta_0 - sum_j (x - o_j) / beta_j`` (so ``grad log beta = -2 a``),
    ``w = x - x_T``. Returns ``(special, log_phi, log_grad_norm, phi, mag, direction (3))``;
    ``special`` flags the target sphere (``s = 0``) and a vanishing ``g``, where the caller overrides;
    ``mag = phi w |g|`` is ``|grad phi|`` unless it is below ``_TINY_GRAD``, where the caller takes
    ``exp(log_grad_norm)`` instead (vectorized code then pays that exp only in blocks that need it).
    """
    dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    s = (dt - r_t) * (dt + r_t)  # ||x - x_T||^2 - r_T^2 without cancelling near the sphere; J = s^2
    lj = 2.0 * _log(abs(s))
    # z = k log J - log beta; log phi = -softplus(-z) / k; w = beta / (J^k + beta) = sigmoid(-z)
    z = k * lj - lb
    e = _exp(-abs(z))
    u = 1.0 + e
    lu = _log(u)
    q = e / (u - 1.0)
    l1 = e if u == 1.0 else lu * q  # log1p(e), Kahan's way (within a few ulps)
    pos = z > 0.0
    sp_neg = l1 + (0.0 if pos else -z)  # softplus(-z)
    sp_pos = l1 + (z if pos else 0.0)  # softplus(z)
    wt = (e if pos else 1.0) / u
    ik = 1.0 / k  # loop invariant in the vectorized loop
    lphi = -sp_neg * ik
    ph = _exp(lphi)
    # g = grad log J - grad log beta / k = 4 (x - x_T) / s + (2 / k) a; grad phi = phi w g
    c = 2.0 * ik
    t = 4.0 / s
    g0 = t * w0 + c * a0
    g1 = t * w1 + c * a1
    g2 = t * w2 + c * a2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    lg = lphi - sp_pos + _log(gn)
    inv = 1.0 / gn
    d0 = g0 * inv
    d1 = g1 * inv
    d2 = g2 * inv
    mag = ph * wt * gn  # <= |g|: never overflows
    special = (s == 0.0) | (gn == 0.0) | (s != s)
    return special, lphi, lg, ph, mag, d0, d1, d2


@numba.njit(**_JIT)
def _core_s(lb, a0, a1, a2, w0, w1, w2, r_t, k):  # type: ignore[no-untyped-def]
    """:func:`_core` as a function of its own, for the scalar paths (same operations, same bits)."""
    return _core(lb, a0, a1, a2, w0, w1, w2, r_t, k)


@numba.njit(**_JIT)
def _log_s(x):  # type: ignore[no-untyped-def]
    return _log(x)


@numba.njit(**_JIT)
def _exp_s(x):  # type: ignore[no-untyped-def]
    return _exp(x)


# Inlining at numba's IR level (``inline="always"``) copies and retypes the callee at every call site, which
# is slow to compile: it is kept to where it matters, the vectorized loop of ``_rows_block`` and the
# helpers that take arrays (so that their reference counting can be pruned); the scalar paths call the
# ``_s`` functions above, compiled once.


@numba.njit(inline="always", **_JIT)
def _beta(x0, x1, x2, three, oc, io, orad, rho0):  # type: ignore[no-untyped-def]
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
            lb = _log_s(b0)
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
                    lb += _log_s(prod)
                    prod = 1.0
            else:
                lb += _log_s(bj)
        elif bj == 0.0:
            zero = j + 1
        else:  # inside obstacle j (or NaN)
            ok = False
    lb += _log_s(prod)
    u0 = x0  # -grad beta_0 / 2 = x
    u1 = x1
    u2 = x2
    if zero > 0:
        u0 = oc[io, zero - 1, 0] - x0  # -grad beta_j / 2 = -(x - o_j)
        u1 = oc[io, zero - 1, 1] - x1
        u2 = (oc[io, zero - 1, 2] - x2) if three else 0.0
    return ok, zero, lb, a0, a1, a2, u0, u1, u2


@numba.njit(inline="always", **_JIT)
def _finish(ok, zero, lb, a0, a1, a2, u0, u1, u2, w0, w1, w2, r_t, k):  # type: ignore[no-untyped-def]
    """phi and its gradient from :func:`_beta`'s output and ``w = x - x_T``, every case; scalars only.

    Returns ``(log_phi, log_grad_norm, phi, grad phi (3 components), direction (3 components))``.
    """
    if not ok:
        nan = math.nan
        return nan, nan, nan, nan, nan, nan, nan, nan, nan
    if zero >= 0:
        dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        lj = 2.0 * _log_s(abs((dt - r_t) * (dt + r_t)))
        # On the free-space boundary: phi = 1 and grad phi = -grad(beta) / (k J^k) with
        # grad(beta) = beta_bar_i grad(beta_i) = -2 beta_bar_i u (lb holds log beta_bar_i here).
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        lg = lb + _log_s(2.0 * un) - _log_s(k) - k * lj
        inv = 1.0 / un
        d0 = u0 * inv
        d1 = u1 * inv
        d2 = u2 * inv
        if lg < _LOG_HUGE:
            mag = _exp_s(lg)
            return 0.0, lg, 1.0, mag * d0, mag * d1, mag * d2, d0, d1, d2
        # |grad phi| beyond float64 (small worlds at large k): +-inf along the direction, 0 where it is 0
        big = math.inf
        gr0 = math.copysign(big, d0) if d0 != 0.0 else 0.0
        gr1 = math.copysign(big, d1) if d1 != 0.0 else 0.0
        gr2 = math.copysign(big, d2) if d2 != 0.0 else 0.0
        return 0.0, lg, 1.0, gr0, gr1, gr2, d0, d1, d2
    special, lphi, lg, ph, mag, d0, d1, d2 = _core_s(lb, a0, a1, a2, w0, w1, w2, r_t, k)
    if not (mag > _TINY_GRAD):  # the product underflowed: from the exact logarithm instead
        mag = _exp_s(lg)
    if special:
        dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if (dt - r_t) * (dt + r_t) == 0.0:  # on the target sphere: phi = 0, no gradient (Proposition 1)
            return -math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        return lphi, -math.inf, ph, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0  # a critical point, hit exactly
    return lphi, lg, ph, mag * d0, mag * d1, mag * d2, d0, d1, d2


@numba.njit(inline="always", **_JIT)
def _point(x0, x1, x2, three, oc, io, orad, t0, t1, t2, r_t, rho0, k):  # type: ignore[no-untyped-def]
    """Every case of one point: ``(log_phi, log_grad_norm, phi, grad (3), direction (3))``."""
    ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc, io, orad, rho0)
    return _finish(ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - t0, x1 - t1, x2 - t2, r_t, k)


# ----------------------------------------------------------------------------- kernels


@numba.njit(**_JIT)
def eval_point(x, oc, orad, tc, r_t, rho0, k, out_dir, p):  # type: ignore[no-untyped-def]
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
def _eval_one(x, oc, orad, tc, r_t, rho0, k, buf):  # type: ignore[no-untyped-def]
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
def _rows_scalar(  # type: ignore[no-untyped-def]
    x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st, sel
):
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
def _rows_block(  # type: ignore[no-untyped-def]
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
    X,
    A,
    V,
    R,
    prod,
    good,
):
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
            0.0 + _log(prod[i]), A[0, i], A[1, i], A[2, i], V[0, i], V[1, i], V[2, i], r_t, k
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
            mag2 = _exp(R[2, i])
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
def _eval_serial(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):  # type: ignore[no-untyped-def]
    # a leading axis of length 1 is shared by every point (x, obstacle centers, target centers independently)
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    P = o_phi.shape[0]
    if P < 16:
        _rows_scalar(
            x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, 0, P, sx, so, st,
            np.empty(0, np.bool_),
        )  # fmt: skip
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
            x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st,
            X, A, V, R, prod, good,
        )  # fmt: skip


@numba.njit(parallel=True, **_JIT)
def _eval_parallel(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):  # type: ignore[no-untyped-def]
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    P = o_phi.shape[0]
    for b in numba.prange((P + _BLOCK - 1) // _BLOCK):
        lo = b * _BLOCK
        hi = min(lo + _BLOCK, P)
        _rows_block(
            x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg, lo, hi, sx, so, st,
            np.empty((3, _BLOCK)), np.empty((3, _BLOCK)), np.empty((3, _BLOCK)), np.empty((7, _BLOCK)),
            np.empty(_BLOCK), np.empty(_BLOCK, np.bool_),
        )  # fmt: skip


# ----------------------------------------------------------------------------- Python entry points


def _check_k(k: float) -> float:
    try:
        kf = float(k)
    except (TypeError, ValueError):
        kf = math.nan
    if not (1.0 <= kf < math.inf):
        raise ValueError(f"k must be a finite number >= 1 (the paper's tuning parameter), got {k!r}")
    return kf


def _rows(a: FloatArray, batch: tuple[int, ...], shape: tuple[int, ...], tail: tuple[int, ...]) -> FloatArray:
    """``a`` (batch + tail) as rows for the kernel: 1 row if shared by all points, else one per point."""
    size = math.prod(batch)
    if size == 1:
        return a.reshape((1,) + tail)
    if batch == shape:
        return a.reshape((size,) + tail)
    return np.broadcast_to(a, shape + tail).reshape((math.prod(shape),) + tail)


def _plain(a: FloatArray) -> FloatArray:
    """``a`` as a C-contiguous, writable array (copied only if it is not), so that the batch kernels see
    one array type and compile once (a read-only broadcast view is a type of its own to numba)."""
    flags = a.flags
    return a if flags.c_contiguous and flags.writeable else np.array(a, order="C")


def _run(x, oc, orad, tc, r_t, rho0, k, P, n):  # type: ignore[no-untyped-def]
    x, oc, orad, tc = _plain(x), _plain(oc), _plain(orad), _plain(tc)
    o_phi = np.empty(P)
    o_lphi = np.empty(P)
    o_grad = np.empty((P, n))
    o_dir = np.empty((P, n))
    o_lg = np.empty(P)
    fn = _eval_parallel if P >= _PARALLEL_MIN else _eval_serial
    fn(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg)
    return o_phi, o_lphi, o_grad, o_dir, o_lg


def evaluate(world: SphereWorld, x: ArrayLike, k: float) -> NavEval:
    """phi, log phi, grad phi, its direction and log-magnitude at ``x``; see the module docstring.

    ``x`` of shape ``(..., n)`` broadcasts against ``world.batch_shape``. A single point in a single
    world (``x`` of shape ``(n,)``) returns 0-d arrays (views of one small buffer) and costs a few
    microseconds; for a hot loop over a batch of worlds see :func:`evaluate_batch`.
    """
    if not (type(k) is float and 1.0 <= k < math.inf):
        k = _check_k(k)
    if type(x) is not np.ndarray or x.dtype is not _F64:
        x = np.asarray(x, dtype=np.float64)
    oc = world.obstacle_centers
    tc = world.target_center
    n = tc.shape[-1]
    if x.ndim == 1 and tc.ndim == 1 and oc.ndim == 2 and x.shape[0] == n:  # one point, one world
        buf = np.empty(2 * n + 3)
        _eval_one(x, oc, world.obstacle_radii, tc, world.target_radius, world.rho0, k, buf)
        i = 2 * n
        return _new_eval(NavEval, (buf[i, ...], buf[i + 1, ...], buf[:n], buf[n:i], buf[i + 2, ...]))
    if x.ndim < 1 or x.shape[-1] != n:
        raise ValueError(f"x must have shape (..., {n}) for this {n}-D world, got shape {x.shape}")
    orad = world.obstacle_radii
    r_t = world.target_radius
    rho0 = world.rho0
    bx = x.shape[:-1]
    bt = tc.shape[:-1]
    bo = oc.shape[:-2]
    if bx == bt == bo and x.ndim == 2:  # (B, n) points in B worlds: no reshaping at all
        return NavEval(*_run(x, oc, orad, tc, r_t, rho0, k, x.shape[0], n))
    if bx == bt == bo or bt == bo == ():  # no broadcasting among the batch shapes
        shape = bx
    elif bx == () and bt == bo:  # one point shared by every world
        shape = bt
    else:
        try:
            shape = tuple(np.broadcast_shapes(bx, bt, bo))
        except ValueError:
            raise ValueError(
                f"x of shape {x.shape} does not broadcast against the world's batch shape "
                f"{np.broadcast_shapes(bt, bo)}: x must have shape (..., {n}) with ... broadcasting to it"
            ) from None
    m = orad.shape[0]
    P = math.prod(shape)
    outs = _run(
        _rows(x, bx, shape, (n,)), _rows(oc, bo, shape, (m, n)), orad, _rows(tc, bt, shape, (n,)),
        r_t, rho0, k, P, n,
    )  # fmt: skip
    o_phi, o_lphi, o_grad, o_dir, o_lg = outs
    return NavEval(
        o_phi.reshape(shape),
        o_lphi.reshape(shape),
        o_grad.reshape(shape + (n,)),
        o_dir.reshape(shape + (n,)),
        o_lg.reshape(shape),
    )


def evaluate_batch(
    rho0: float,
    obstacle_centers: FloatArray,
    obstacle_radii: FloatArray,
    target_center: FloatArray,
    target_radius: float,
    x: FloatArray,
    k: float,
    out: NavEval | None = None,
) -> NavEval:
    """Low-level entry point for hot loops: one point per world, no world validation, no broadcasting.

    Parameters
    ----------
    rho0, obstacle_radii, target_radius:
        As in :class:`~navgame.core.world.SphereWorld` (float, ``(m,)`` float64, float).
    obstacle_centers:
        float64 array ``(B, m, n)``, or ``(1, m, n)`` shared by all points; ``n`` is 2 or 3.
    target_center:
        float64 array ``(B, n)`` or ``(1, n)``.
    x:
        float64 array ``(B, n)`` (or ``(1, n)``): ``x[b]`` is evaluated in world ``b``.
    k:
        The tuning parameter, finite and ``>= 1``.
    out:
        Optional :class:`NavEval` of preallocated float64 arrays with shapes ``(B,)``, ``(B,)``,
        ``(B, n)``, ``(B, n)``, ``(B,)``, written in place and returned (no allocation at all).

    Only the shapes and ``k`` are checked (a few hundred nanoseconds); the caller promises a valid world
    (:meth:`SphereWorld.check`). Results are those of :func:`evaluate`, bit for bit.
    """
    if not (type(k) is float and 1.0 <= k < math.inf):
        k = _check_k(k)
    try:
        B, n = x.shape
        Bo, m, no = obstacle_centers.shape
        Bt, nt = target_center.shape
        (mr,) = obstacle_radii.shape
    except (ValueError, AttributeError):
        Bo = -1
    if Bo < 0 or not (n == no == nt and m == mr and (n == 2 or n == 3)):
        raise ValueError(
            "evaluate_batch needs x (B, n), obstacle_centers (B, m, n), obstacle_radii (m,), target_center "
            f"(B, n) with n in (2, 3); got {np.shape(x)}, {np.shape(obstacle_centers)}, "
            f"{np.shape(obstacle_radii)}, {np.shape(target_center)}"
        )
    if not (Bo == B or Bo == 1) or not (Bt == B or Bt == 1):
        if B == 1 and (Bo == Bt or Bo == 1 or Bt == 1):
            B = max(Bo, Bt)
        else:
            raise ValueError(
                f"evaluate_batch: the leading axes of x {x.shape}, obstacle_centers {obstacle_centers.shape} "
                f"and target_center {target_center.shape} must agree (or be 1, shared by every point)"
            )
    fn = _eval_parallel if B >= _PARALLEL_MIN else _eval_serial
    if out is None:
        out = _new_eval(NavEval, (np.empty(B), np.empty(B), np.empty((B, n)), np.empty((B, n)), np.empty(B)))
    elif (
        out.phi.shape != (B,)
        or out.log_phi.shape != (B,)
        or out.log_grad_norm.shape != (B,)
        or out.grad.shape != (B, n)
        or out.direction.shape != (B, n)
    ):
        raise ValueError(f"evaluate_batch: out arrays must have shapes (B,) and (B, n) = ({B},), ({B}, {n})")
    fn(
        x, obstacle_centers, obstacle_radii, target_center, float(target_radius), float(rho0), k,
        out.phi, out.log_phi, out.grad, out.direction, out.log_grad_norm,
    )  # fmt: skip
    return out


def phi(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """The navigation function (1) at ``x`` (shape ``(..., n)``); NaN outside the closed free space."""
    return evaluate(world, x, k).phi


def log_phi(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """log phi at ``x``; ``-inf`` on the target sphere."""
    return evaluate(world, x, k).log_phi


def grad_phi(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """The analytic gradient of phi at ``x`` (shape ``(..., n)``); see :func:`evaluate` for its direction
    and log-magnitude where it underflows."""
    return evaluate(world, x, k).grad


# ----------------------------------------------------------------------------- Hessians (numpy)


def _terms(world: SphereWorld, x: ArrayLike) -> tuple[FloatArray, ...]:
    x = np.asarray(x, dtype=np.float64)
    dT = x - world.target_center
    dt = np.linalg.norm(dT, axis=-1)
    s = (dt - world.target_radius) * (dt + world.target_radius)
    xn = np.linalg.norm(x, axis=-1)
    b0 = (world.rho0 - xn) * (world.rho0 + xn)
    dO = x[..., None, :] - world.obstacle_centers
    do = np.linalg.norm(dO, axis=-1)
    bj = (do - world.obstacle_radii) * (do + world.obstacle_radii)
    return x, dT, s, b0, dO, bj


def hess_log_phihat(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """Hessian of ``L = log J - log(beta) / k = (1/k) log(J^k / beta)``, shape ``(..., n, n)``.

    This is the stable stand-in for the Hessian of phi: at a critical point of phi off the target sphere
    ``grad L = 0`` and ``hess phi = phi * w * hess L`` with ``phi * w > 0``, so both have the same
    eigenvalue signs (the same Morse index) while ``hess L`` stays in float64's range at any k.
    """
    k = _check_k(k)
    x, dT, s, b0, dO, bj = _terms(world, x)
    eye = np.eye(world.n)
    outer = lambda u: u[..., :, None] * u[..., None, :]  # noqa: E731
    h = 4.0 * eye / s[..., None, None] - 8.0 * outer(dT) / (s**2)[..., None, None]
    # -(1/k) * hess log beta0, hess log beta0 = -2I/b0 - 4 x x^T / b0^2
    h = h + (2.0 * eye / b0[..., None, None] + 4.0 * outer(x) / (b0**2)[..., None, None]) / k
    # -(1/k) * hess log beta_j, hess log beta_j = 2I/bj - 4 d d^T / bj^2
    hj = 2.0 * eye / bj[..., None, None] - 4.0 * outer(dO) / (bj**2)[..., None, None]
    return h - hj.sum(axis=-3) / k


def hess_phi(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """The Hessian of phi, shape ``(..., n, n)``: ``phi w [hess L + (w - k(1 - w)) g g^T]``.

    It underflows to 0 on the plateaus at large k; classify critical points with
    :func:`hess_log_phihat` instead.
    """
    k = _check_k(k)
    ev = evaluate(world, x, k)
    x, dT, s, b0, dO, bj = _terms(world, x)
    lj = 2.0 * np.log(np.abs(s))
    lb = np.log(b0) + np.log(bj).sum(axis=-1)
    z = k * lj - lb
    w = np.exp(-np.logaddexp(0.0, z))
    g = 4.0 * dT / s[..., None] + 2.0 * x / b0[..., None] / k - (2.0 * dO / bj[..., None]).sum(axis=-2) / k
    hl = hess_log_phihat(world, x, k)
    with np.errstate(under="ignore"):
        scale = np.exp(ev.log_phi - np.logaddexp(0.0, z))
    coef = w - k * (1.0 - w)
    return scale[..., None, None] * (hl + coef[..., None, None] * g[..., :, None] * g[..., None, :])
