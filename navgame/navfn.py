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

Entry points: :func:`evaluate` (a :class:`~navgame.world.SphereWorld`, any broadcastable ``x``; a
single point costs a couple of microseconds), :func:`evaluate_batch` (the low-level one for hot loops:
raw arrays, one point per world, no validation, optional preallocated outputs) and, for other numba
kernels, ``_eval_point``. All three run the same per-point code and give identical bits; each point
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
from numpy.typing import ArrayLike, NDArray

from navgame.world import SphereWorld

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


# ----------------------------------------------------------------------------- numba kernels


@numba.njit(inline="always", **_JIT)
def _beta(x0, x1, x2, three, oc, io, orad, rho0):  # type: ignore[no-untyped-def]
    """The obstacle part of one point, in a single pass over the obstacles of world ``io`` of ``oc``.

    Returns ``(ok, zero, log_beta, a0, a1, a2, u0, u1, u2)``: ``ok`` False outside the closed free space;
    ``zero`` which ``beta_i`` vanishes (-1 none, 0 the workspace boundary, ``j + 1`` obstacle ``j``);
    ``log_beta`` is ``log beta`` (``log beta_bar_i`` when ``beta_i = 0``), accumulated as a range-guarded
    product; ``a = x / beta_0 - sum_j (x - o_j) / beta_j`` so that ``grad log beta = -2 a``; ``u`` is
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
            lb = math.log(b0)
    elif ok:
        zero = 0
    m = orad.shape[0]
    for j in range(m):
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
                    lb += math.log(prod)
                    prod = 1.0
            else:
                lb += math.log(bj)
        elif bj == 0.0:
            zero = j + 1
        else:  # inside obstacle j (or NaN)
            ok = False
    lb += math.log(prod)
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
    """phi and its gradient from :func:`_beta`'s output and ``w = x - x_T``; scalars only.

    Returns ``(log_phi, log_grad_norm, phi, grad phi (3 components), direction (3 components))``.
    """
    if not ok:
        nan = math.nan
        return nan, nan, nan, nan, nan, nan, nan, nan, nan
    dt = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    s = (dt - r_t) * (dt + r_t)  # ||x - x_T||^2 - r_T^2, J = s^2
    if s == 0.0:  # on the target sphere: phi = 0, the gradient vanishes (Proposition 1)
        return -math.inf, -math.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    lj = 2.0 * math.log(abs(s))
    if zero >= 0:
        # On the free-space boundary: phi = 1 and grad phi = -grad(beta) / (k J^k) with
        # grad(beta) = beta_bar_i grad(beta_i) = -2 beta_bar_i u (lb holds log beta_bar_i here).
        un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        lg = lb + math.log(2.0 * un) - math.log(k) - k * lj
        inv = 1.0 / un
        d0 = u0 * inv
        d1 = u1 * inv
        d2 = u2 * inv
        if lg < _LOG_HUGE:
            mag = math.exp(lg)
            return 0.0, lg, 1.0, mag * d0, mag * d1, mag * d2, d0, d1, d2
        # |grad phi| beyond float64 (tiny worlds at large k): +-inf along the direction, 0 where it is 0
        big = math.inf
        gr0 = math.copysign(big, d0) if d0 != 0.0 else 0.0
        gr1 = math.copysign(big, d1) if d1 != 0.0 else 0.0
        gr2 = math.copysign(big, d2) if d2 != 0.0 else 0.0
        return 0.0, lg, 1.0, gr0, gr1, gr2, d0, d1, d2
    # z = k log J - log beta; log phi = -softplus(-z) / k; w = beta / (J^k + beta) = sigmoid(-z)
    z = k * lj - lb
    e = math.exp(-abs(z))
    u = 1.0 + e
    # log1p(e) through log (Kahan's trick: within a few ulps, and log is twice as fast as log1p)
    l1 = e if u == 1.0 else math.log(u) * (e / (u - 1.0))
    pos = z > 0.0
    sp_neg = l1 + (0.0 if pos else -z)  # softplus(-z)
    sp_pos = l1 + (z if pos else 0.0)  # softplus(z)
    w = (e if pos else 1.0) / u
    lphi = -sp_neg / k
    ph = math.exp(lphi)
    # g = grad log J - grad log beta / k = 4 (x - x_T) / s + (2 / k) a
    c = 2.0 / k
    t = 4.0 / s
    g0 = t * w0 + c * a0
    g1 = t * w1 + c * a1
    g2 = t * w2 + c * a2
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    if gn == 0.0:
        return lphi, -math.inf, ph, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    lg = lphi - sp_pos + math.log(gn)
    inv = 1.0 / gn
    d0 = g0 * inv
    d1 = g1 * inv
    d2 = g2 * inv
    mag = ph * w * gn  # <= |g|: never overflows
    if not (mag > _TINY_GRAD):
        mag = math.exp(lg)
    return lphi, lg, ph, mag * d0, mag * d1, mag * d2, d0, d1, d2


@numba.njit(**_JIT)
def _eval_point(x, oc, orad, tc, r_t, rho0, k, out_dir, p):  # type: ignore[no-untyped-def]
    """Numba-level entry point for other kernels: point ``x`` (n,), world ``oc`` (m, n), ``tc`` (n,).

    Writes the gradient's direction into ``out_dir[p]`` and returns ``(log_phi, log_grad_norm)``. No checks.
    """
    three = x.shape[0] == 3
    x0 = x[0]
    x1 = x[1]
    x2 = x[2] if three else 0.0
    ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc[None], 0, orad, rho0)
    lp, lg, _ph, _g0, _g1, _g2, u0, u1, u2 = _finish(
        ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - tc[0], x1 - tc[1], (x2 - tc[2]) if three else 0.0, r_t, k
    )
    out_dir[p, 0] = u0
    out_dir[p, 1] = u1
    if three:
        out_dir[p, 2] = u2
    return lp, lg


@numba.njit(**_JIT)
def _eval_one(x, oc, orad, tc, r_t, rho0, k, buf):  # type: ignore[no-untyped-def]
    """One point, one world; ``buf`` (2n + 3,) gets grad, direction, phi, log phi, log |grad|."""
    three = x.shape[0] == 3
    n = x.shape[0]
    x0 = x[0]
    x1 = x[1]
    x2 = x[2] if three else 0.0
    ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc[None], 0, orad, rho0)
    lp, lg, ph, gr0, gr1, gr2, u0, u1, u2 = _finish(
        ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - tc[0], x1 - tc[1], (x2 - tc[2]) if three else 0.0, r_t, k
    )
    buf[0] = gr0
    buf[1] = gr1
    buf[n] = u0
    buf[n + 1] = u1
    if three:
        buf[2] = gr2
        buf[5] = u2
    buf[2 * n] = ph
    buf[2 * n + 1] = lp
    buf[2 * n + 2] = lg


@numba.njit(**_JIT)
def _eval_serial(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):  # type: ignore[no-untyped-def]
    three = x.shape[1] == 3
    # a leading axis of length 1 is shared by every point (x, obstacle centers, target centers independently)
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    for p in range(o_phi.shape[0]):
        ix = p * sx
        it = p * st
        x0 = x[ix, 0]
        x1 = x[ix, 1]
        x2 = x[ix, 2] if three else 0.0
        ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc, p * so, orad, rho0)
        w2 = (x2 - tc[it, 2]) if three else 0.0
        lp, lg, ph, gr0, gr1, gr2, u0, u1, u2 = _finish(
            ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - tc[it, 0], x1 - tc[it, 1], w2, r_t, k
        )
        o_phi[p] = ph
        o_lphi[p] = lp
        o_lg[p] = lg
        o_dir[p, 0] = u0
        o_dir[p, 1] = u1
        o_grad[p, 0] = gr0
        o_grad[p, 1] = gr1
        if three:
            o_dir[p, 2] = u2
            o_grad[p, 2] = gr2


@numba.njit(parallel=True, **_JIT)
def _eval_parallel(x, oc, orad, tc, r_t, rho0, k, o_phi, o_lphi, o_grad, o_dir, o_lg):  # type: ignore[no-untyped-def]
    three = x.shape[1] == 3
    sx = 1 if x.shape[0] > 1 else 0
    so = 1 if oc.shape[0] > 1 else 0
    st = 1 if tc.shape[0] > 1 else 0
    for p in numba.prange(o_phi.shape[0]):
        ix = p * sx
        it = p * st
        x0 = x[ix, 0]
        x1 = x[ix, 1]
        x2 = x[ix, 2] if three else 0.0
        ok, zero, lb, a0, a1, a2, u0, u1, u2 = _beta(x0, x1, x2, three, oc, p * so, orad, rho0)
        w2 = (x2 - tc[it, 2]) if three else 0.0
        lp, lg, ph, gr0, gr1, gr2, u0, u1, u2 = _finish(
            ok, zero, lb, a0, a1, a2, u0, u1, u2, x0 - tc[it, 0], x1 - tc[it, 1], w2, r_t, k
        )
        o_phi[p] = ph
        o_lphi[p] = lp
        o_lg[p] = lg
        o_dir[p, 0] = u0
        o_dir[p, 1] = u1
        o_grad[p, 0] = gr0
        o_grad[p, 1] = gr1
        if three:
            o_dir[p, 2] = u2
            o_grad[p, 2] = gr2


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


def _run(x, oc, orad, tc, r_t, rho0, k, P, n):  # type: ignore[no-untyped-def]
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
    world (``x`` of shape ``(n,)``) returns 0-d arrays and costs about a microsecond or two; for a hot
    loop over a batch of worlds see :func:`evaluate_batch`.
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
    if bx == bt == bo:
        shape = bx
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
        As in :class:`~navgame.world.SphereWorld` (float, ``(m,)`` float64, float).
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
    k = _check_k(k)
    if x.ndim != 2 or obstacle_centers.ndim != 3 or target_center.ndim != 2 or obstacle_radii.ndim != 1:
        raise ValueError(
            "evaluate_batch needs x (B, n), obstacle_centers (B, m, n), obstacle_radii (m,), "
            f"target_center (B, n); got {x.shape}, {obstacle_centers.shape}, {obstacle_radii.shape}, "
            f"{target_center.shape}"
        )
    B = max(x.shape[0], obstacle_centers.shape[0], target_center.shape[0])
    n = x.shape[1]
    m = obstacle_radii.shape[0]
    if (
        n not in (2, 3)
        or obstacle_centers.shape[1:] != (m, n)
        or target_center.shape[1] != n
        or x.shape[0] not in (1, B)
        or obstacle_centers.shape[0] not in (1, B)
        or target_center.shape[0] not in (1, B)
    ):
        raise ValueError(
            f"evaluate_batch: inconsistent shapes x {x.shape}, obstacle_centers {obstacle_centers.shape}, "
            f"obstacle_radii {obstacle_radii.shape}, target_center {target_center.shape}; need (B, n), "
            "(B, m, n), (m,), (B, n) with n in (2, 3) (a leading 1 is shared)"
        )
    fn = _eval_parallel if B >= _PARALLEL_MIN else _eval_serial
    if out is None:
        out = NavEval(np.empty(B), np.empty(B), np.empty((B, n)), np.empty((B, n)), np.empty(B))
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
