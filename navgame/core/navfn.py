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
kernels, :func:`navgame.core.navfn_kernels.eval_point`. All three run the same per-point code and give identical bits; each point
is independent of the others (serial and ``prange`` results agree exactly).

Shapes: ``x`` has shape ``(..., n)`` and broadcasts against the world's batch: ``x`` of shape ``(B, n)`` with
a world of batch ``(B,)`` evaluates one point per world; ``(P, 1, n)`` evaluates ``P`` points in each of
``B`` worlds.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core.navfn_kernels import PARALLEL_MIN, eval_one, eval_parallel, eval_serial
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
_F64 = np.dtype(np.float64)
_new_eval = tuple.__new__  # NavEval(...) without the NamedTuple's Python-level __new__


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


def _run(x, oc, orad, tc, r_t, rho0, k, P, n):
    x, oc, orad, tc = _plain(x), _plain(oc), _plain(orad), _plain(tc)
    o_phi = np.empty(P)
    o_lphi = np.empty(P)
    o_grad = np.empty((P, n))
    o_dir = np.empty((P, n))
    o_lg = np.empty(P)
    fn = eval_parallel if P >= PARALLEL_MIN else eval_serial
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
        eval_one(x, oc, world.obstacle_radii, tc, world.target_radius, world.rho0, k, buf)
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
        _rows(x, bx, shape, (n,)),
        _rows(oc, bo, shape, (m, n)),
        orad,
        _rows(tc, bt, shape, (n,)),
        r_t,
        rho0,
        k,
        P,
        n,
    )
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
    fn = eval_parallel if B >= PARALLEL_MIN else eval_serial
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
        x,
        obstacle_centers,
        obstacle_radii,
        target_center,
        float(target_radius),
        float(rho0),
        k,
        out.phi,
        out.log_phi,
        out.grad,
        out.direction,
        out.log_grad_norm,
    )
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
