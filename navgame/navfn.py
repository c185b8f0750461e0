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
as far as float64 can hold it.

Domain: the closed free space (workspace ball minus open obstacles; the target ball is free space).
There every output is finite: ``phi = 0`` on the target sphere (gradient 0, direction 0), ``phi = 1`` on
the free-space boundary (gradient ``-grad beta / (k J^k)``, nonzero). Outside the closed free space every
output is NaN.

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
    "phi",
    "log_phi",
    "grad_phi",
    "hess_phi",
    "hess_log_phihat",
]

FloatArray = NDArray[np.float64]
_PARALLEL_MIN = 4096


class NavEval(NamedTuple):
    """Everything the controller and the benchmark need from one evaluation."""

    phi: FloatArray
    """phi(x), shape ``(...)``, in [0, 1]."""
    log_phi: FloatArray
    """log phi(x); ``-inf`` on the target sphere."""
    grad: FloatArray
    """grad phi, shape ``(..., n)``; underflows to 0 where its magnitude is below ~1e-308."""
    direction: FloatArray
    """Unit vector along grad phi, shape ``(..., n)``; 0 where the gradient vanishes (target sphere)."""
    log_grad_norm: FloatArray
    """log ||grad phi||, exact where ``grad`` underflows; ``-inf`` where the gradient vanishes."""


@numba.njit(cache=True, fastmath=False, inline="always")
def _softplus(y: float) -> float:
    if y > 0:
        return y + math.log1p(math.exp(-y))
    return math.log1p(math.exp(y))


@numba.njit(cache=True, fastmath=False)
def _eval_point(x, oc, orad, tc, r_t, rho0, k, out_dir, p):  # type: ignore[no-untyped-def]
    """Evaluate one point; writes the direction into ``out_dir[p]``; returns (log_phi, log_grad_norm)."""
    n = x.shape[0]
    m = orad.shape[0]
    nan = math.nan
    # --- target: s = ||x - xT||^2 - rT^2, computed as (d - r)(d + r) for accuracy near the sphere
    dt2 = 0.0
    for a in range(n):
        v = x[a] - tc[a]
        dt2 += v * v
    dt = math.sqrt(dt2)
    s = (dt - r_t) * (dt + r_t)
    # --- workspace boundary
    xx = 0.0
    for a in range(n):
        xx += x[a] * x[a]
    xn = math.sqrt(xx)
    b0 = (rho0 - xn) * (rho0 + xn)
    if not (b0 >= 0.0):
        for a in range(n):
            out_dir[p, a] = nan
        return nan, nan
    zero_idx = -1  # which beta_i vanishes (-1: none; 0: boundary; j+1: obstacle j)
    log_beta = 0.0
    if b0 == 0.0:
        zero_idx = 0
    else:
        log_beta += math.log(b0)
    for j in range(m):
        d2 = 0.0
        for a in range(n):
            v = x[a] - oc[j, a]
            d2 += v * v
        d = math.sqrt(d2)
        bj = (d - orad[j]) * (d + orad[j])
        if not (bj >= 0.0):
            for a in range(n):
                out_dir[p, a] = nan
            return nan, nan
        if bj == 0.0:
            zero_idx = j + 1
        else:
            log_beta += math.log(bj)
    if s == 0.0:
        # On the target sphere: phi = 0 and the gradient vanishes (Proposition 1).
        for a in range(n):
            out_dir[p, a] = 0.0
        return -math.inf, -math.inf
    log_j = 2.0 * math.log(abs(s))
    if zero_idx >= 0:
        # On the free-space boundary: phi = 1, grad phi = -grad(beta) / (k J^k), grad(beta) = beta_bar_i grad beta_i.
        g2 = 0.0
        if zero_idx == 0:
            for a in range(n):
                out_dir[p, a] = x[a]  # -grad beta_0 = 2x
                g2 += x[a] * x[a]
        else:
            j = zero_idx - 1
            for a in range(n):
                v = -(x[a] - oc[j, a])  # -grad beta_j = -2(x - o_j)
                out_dir[p, a] = v
                g2 += v * v
        gn = math.sqrt(g2)
        for a in range(n):
            out_dir[p, a] /= gn
        # log|grad phi| = log beta_bar_i + log(2 gn) - log k - k log J ; log_beta holds log beta_bar_i here
        return 0.0, log_beta + math.log(2.0 * gn) - math.log(k) - k * log_j
    z = k * log_j - log_beta
    lphi = -_softplus(-z) / k
    lw = -_softplus(z)
    # g = grad log J - grad log beta / k
    inv_k = 1.0 / k
    g2 = 0.0
    for a in range(n):
        ga = 4.0 * (x[a] - tc[a]) / s + 2.0 * x[a] / b0 * inv_k
        out_dir[p, a] = ga
    for j in range(m):
        d2 = 0.0
        for a in range(n):
            v = x[a] - oc[j, a]
            d2 += v * v
        d = math.sqrt(d2)
        bj = (d - orad[j]) * (d + orad[j])
        c = 2.0 * inv_k / bj
        for a in range(n):
            out_dir[p, a] -= c * (x[a] - oc[j, a])
    for a in range(n):
        g2 += out_dir[p, a] * out_dir[p, a]
    gn = math.sqrt(g2)
    if gn == 0.0:
        return lphi, -math.inf
    for a in range(n):
        out_dir[p, a] /= gn
    return lphi, lphi + lw + math.log(gn)


@numba.njit(cache=True)
def _eval_serial(x, oc, orad, tc, r_t, rho0, k, out_lphi, out_dir, out_lg):  # type: ignore[no-untyped-def]
    for p in range(x.shape[0]):
        lp, lg = _eval_point(x[p], oc[p], orad, tc[p], r_t, rho0, k, out_dir, p)
        out_lphi[p] = lp
        out_lg[p] = lg


@numba.njit(cache=True, parallel=True)
def _eval_parallel(x, oc, orad, tc, r_t, rho0, k, out_lphi, out_dir, out_lg):  # type: ignore[no-untyped-def]
    for p in numba.prange(x.shape[0]):
        lp, lg = _eval_point(x[p], oc[p], orad, tc[p], r_t, rho0, k, out_dir, p)
        out_lphi[p] = lp
        out_lg[p] = lg


def _check_k(k: float) -> float:
    k = float(k)
    if not (math.isfinite(k) and k >= 1.0):
        raise ValueError(f"k must be a finite number >= 1 (the paper's tuning parameter), got {k}")
    return k


def _broadcast(world: SphereWorld, x: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, tuple[int, ...]]:
    x = np.asarray(x, dtype=np.float64)
    n = world.n
    if x.ndim < 1 or x.shape[-1] != n:
        raise ValueError(f"x must have shape (..., {n}) for this {n}-D world, got shape {x.shape}")
    shape = np.broadcast_shapes(x.shape[:-1], world.target_center.shape[:-1], world.obstacle_centers.shape[:-2])
    xs = np.broadcast_to(x, shape + (n,)).reshape(-1, n)
    tc = np.broadcast_to(world.target_center, shape + (n,)).reshape(-1, n)
    oc = np.broadcast_to(world.obstacle_centers, shape + (world.m, n)).reshape(-1, world.m, n)
    return xs, oc, tc, shape


def evaluate(world: SphereWorld, x: ArrayLike, k: float) -> NavEval:
    """phi, log phi, grad phi, its direction and log-magnitude at ``x``; see the module docstring."""
    k = _check_k(k)
    xs, oc, tc, shape = _broadcast(world, x)
    n = world.n
    P = xs.shape[0]
    lphi = np.empty(P)
    lg = np.empty(P)
    d = np.empty((P, n))
    fn = _eval_parallel if P >= _PARALLEL_MIN else _eval_serial
    fn(xs, oc, world.obstacle_radii, tc, world.target_radius, world.rho0, k, lphi, d, lg)
    ph = np.exp(lphi)  # underflow to 0 is silent under numpy's default errstate
    grad = np.exp(lg)[:, None] * d
    return NavEval(
        ph.reshape(shape),
        lphi.reshape(shape),
        grad.reshape(shape + (n,)),
        d.reshape(shape + (n,)),
        lg.reshape(shape),
    )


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
