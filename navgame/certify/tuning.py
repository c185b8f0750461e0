r"""Choosing ``eps`` and ``k``: the paper's Tables 1-2, a provable ``k``, and an empirical check.

The design process of Section 3.3 picks the proximity parameter ``eps`` below every upper bound of
Table 1, then the tuning parameter ``k`` above every lower bound of Table 2 (evaluated at that ``eps``).
The bounds come from worst-case estimates (Appendix B.3-B.6) and are very conservative: for a two-obstacle
planar world Table 2 asks for ``k`` in the hundreds or thousands, while the critical points of ``phi``
computed numerically show no spurious local minimum from ``k`` of 1 to a few on.  This module computes both;
``navgame certify`` (:func:`add_arguments`, :func:`run`) prints them for a scenario or a world.

==========================  ===================================================================================
function                    what it returns
==========================  ===================================================================================
:func:`eps_upper_bounds`    Table 1: ``{"prop4": ..., "prop6": ...}`` (upper bounds on ``eps``)
:func:`k_lower_bounds`      Table 2: ``{"prop3": ..., "prop5": ...}`` (lower bounds on ``k``)
:func:`provable_k`          the smallest integer ``k`` meeting Table 2 (``>=`` for Prop. 3, ``>`` for Prop. 5)
:func:`certify`             the ``delta`` giving the smallest provable ``k`` for one world, and the empirical
                            check: a :class:`Certificate`
:func:`empirical_k`         critical points found numerically for a list of ``k``, classified by the Hessian;
                            the smallest ``k`` without a spurious local minimum: an :class:`EmpiricalResult`
:func:`critical_points`     the critical points of ``phi`` at one ``k``: a :class:`KCheck`
==========================  ===================================================================================

Notation: ``r_d`` in the tables is the target radius ``r_T``; ``m`` is the number of interior obstacles;
``delta`` and ``eps`` are those of Assumption 2 (every pair of boundaries at least ``delta + sqrt(eps)``
apart).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core.navfn import evaluate, hess_log_phihat
from navgame.core.world import SphereWorld

__all__ = [
    "Certificate",
    "CriticalPoint",
    "EmpiricalResult",
    "KCheck",
    "certify",
    "critical_points",
    "default_k_values",
    "empirical_k",
    "eps_upper_bounds",
    "expected_index_sum",
    "k_lower_bounds",
    "provable_k",
]

FloatArray = NDArray[np.float64]

#: Relative eigenvalue size below which a critical point is called degenerate.
DEGENERATE_RTOL = 1e-8


# ============================================================================ input validation


def _positive(name: str, value: float, hint: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number, got {value!r}; {hint}") from exc
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {v}; {hint}")
    return v


def _count(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(
            f"{name} must be a non-negative integer (the number of interior obstacles), got {value!r}"
        )
    return int(value)


def _check_common(rho0: float, m: int, r_T: float, delta: float) -> tuple[float, int, float, float]:
    rho0 = _positive("rho0", rho0, "pass the workspace radius")
    m = _count("m", m)
    r_T = _positive("r_T", r_T, "pass the target radius (r_d in the paper's tables)")
    delta = _positive("delta", delta, "pick delta in (0, min pairwise gap) (Assumption 2)")
    if r_T >= rho0:
        raise ValueError(f"r_T = {r_T} must be < rho0 = {rho0}: the target sphere must fit in the workspace")
    if delta >= rho0:
        raise ValueError(
            f"delta = {delta} must be < rho0 = {rho0} (the bounds use powers of rho0 - delta); "
            "pick delta below the world's smallest pairwise gap"
        )
    return rho0, m, r_T, delta


def _check_zeta(zeta: float) -> float:
    try:
        z = float(zeta)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"zeta must be a real number in (0, 1), got {zeta!r}") from exc
    if not (0.0 < z < 1.0):
        raise ValueError(
            f"zeta must lie in (0, 1), got {z}; zeta = r_T / inf ||x_c - x_T|| over the obstacle "
            "neighbourhoods B_j(eps) (B.6), e.g. r_T / (r_T + smallest obstacle-target gap)"
        )
    return z


# ============================================================================ Table 1


def _eps_prop4(rho0: float, m: int, r_T: float, delta: ArrayLike) -> FloatArray:
    """Prop. 4 bound of Table 1, vectorized over ``delta``; see :func:`eps_upper_bounds`."""
    d = np.asarray(delta, dtype=np.float64)
    if m == 0:
        return np.full(d.shape, math.inf)
    a = rho0 - d  # rho0 - delta
    c = 2.0 * rho0 - r_T - d  # 2 rho0 - r_T - delta
    numer = 2.0 * d**4 * a ** (m - 1) * (((r_T + d) / c) ** 2 + 1.0)
    bracket = a ** (m - 1) + (m - 1) * a ** (m - 2) + m * (m * m - 2 * m + 2) * a ** (m - 3) + (m - 1) ** 2
    denom = (
        6.0 * m * a ** (m - 1) * c**5 / (d + r_T)
        + 32.0 * m * a**5 / d**2
        + 2.0 * c**4 * a ** (m - 1) * bracket
    )
    return numer / denom


def _eps_prop6(rho0: float, m: int, zeta: ArrayLike) -> FloatArray:
    """Prop. 6 bound of Table 1, vectorized over ``zeta``; see :func:`eps_upper_bounds`."""
    z = np.asarray(zeta, dtype=np.float64)
    if m <= 1:
        return np.full(z.shape, math.inf)
    return (1.0 - np.sqrt((1.0 + z**2) / 2.0)) / (2.0 ** (2 * m - 3) * (m - 1) * rho0 ** (m - 3))


def eps_upper_bounds(rho0: float, m: int, r_T: float, delta: float, zeta: float) -> dict[str, float]:
    r"""Table 1: the upper bounds on ``eps`` of Propositions 4 and 6.

    **Proposition 4** (no local minima in ``F_0(eps)``), as printed in Table 1 and at the end of B.4:

    .. math::

        \epsilon < 2\delta^4 a^{m-1}\Big[\Big(\tfrac{r_T+\delta}{c}\Big)^2 + 1\Big]
        \Big\{\tfrac{6m a^{m-1} c^5}{\delta + r_T} + \tfrac{32 m a^5}{\delta^2}
        + 2 c^4 a^{m-1}\big[a^{m-1} + (m-1)a^{m-2} + m(m^2-2m+2)a^{m-3} + (m-1)^2\big]\Big\}^{-1}

    with ``a = rho0 - delta`` and ``c = 2 rho0 - r_T - delta``.

    *Reading chosen.*  In Table 1 (and the last display of B.4) the square bracket opened before
    ``(rho0-delta)^(m-1)`` on the third line is never closed.  We close it just before the curly brace, so it
    holds all four terms ``a^(m-1) + (m-1) a^(m-2) + m(m^2-2m+2) a^(m-3) + (m-1)^2``.  That is the bound
    (A5) on ``||hess beta||`` with ``m`` replaced by ``m - 1`` (the omitted product ``beta_bar_j`` has one
    factor fewer; ``(m-1)^2 + 1 = m^2 - 2m + 2``), times ``J <= c^4``: the last term of B's bound (B21).
    (B21 itself is typeset with the bracket closing after its second term and the last two terms outside;
    read against (A5) that is a typesetting slip, and the two readings differ only in the factor
    ``2 c^4 a^(m-1)`` on those two terms.)  The result equals ``-(rho0-delta)^(m-1) A / B`` with ``A``'s bound
    from (B20) and ``B``'s from (B21), the step ``beta_j <= -(rho0-delta)^(m-1) A / B`` of B.4.

    **Proposition 6** (critical points in ``F_0(eps)`` are non-degenerate), as printed:

    .. math::

        \epsilon < \frac{1 - \sqrt{(1 + \zeta^2)/2}}{2^{2m-3}(m-1)\rho_0^{m-3}}

    where ``zeta < 1`` is defined in B.6 by ``r_T = zeta * inf_{B_j(eps)} ||x_c - x_T||``.

    Cases ``m <= 1``: the Prop. 6 bound comes from the bound ``||alpha_j|| < (m-1)(2 rho0)^(2m-3)`` on the
    contribution of the *other* obstacles to ``grad beta``; with ``m <= 1`` there is no other interior
    obstacle, that bound is 0 and Prop. 6 puts no constraint on ``eps``: ``math.inf`` is returned (the
    printed formula would divide by zero).  With ``m = 0`` the set ``F_0(eps)`` near interior obstacles is
    empty, so Prop. 4 is vacuous as well: ``math.inf``.

    :param rho0: workspace radius, > 0
    :param m: number of interior obstacles, >= 0
    :param r_T: target radius (``r_d`` in the tables), in ``(0, rho0)``
    :param delta: the ``delta`` of Assumption 2, in ``(0, rho0)``
    :param zeta: the ``zeta`` of B.6, in ``(0, 1)``
    :return: ``{"prop4": eps_max_4, "prop6": eps_max_6}``; an admissible ``eps`` is below both (strictly)
    :raises ValueError: on a non-finite, non-positive or out-of-range argument, naming it
    """
    rho0, m, r_T, delta = _check_common(rho0, m, r_T, delta)
    z = _check_zeta(zeta)
    return {"prop4": float(_eps_prop4(rho0, m, r_T, delta)), "prop6": float(_eps_prop6(rho0, m, z))}


# ============================================================================ Table 2


def _k_prop3(rho0: float, m: int, r_T: float, delta: ArrayLike, eps: ArrayLike) -> FloatArray:
    d = np.asarray(delta, dtype=np.float64)
    return 2.0 * (2 * m + 1) * (rho0 - d) ** 3 / (r_T * (np.sqrt(eps) + d) ** 2)


def _k_prop5(rho0: float, m: int, delta: ArrayLike) -> FloatArray:
    d = np.asarray(delta, dtype=np.float64)
    return 2.0 * m * (rho0 - d) ** 2 / d**2


def k_lower_bounds(rho0: float, m: int, r_T: float, delta: float, eps: float) -> dict[str, float]:
    r"""Table 2: the lower bounds on ``k`` of Propositions 3 and 5.

    * Prop. 3 (no critical points in ``F_3(eps)``): ``k >= 2(2m+1)(rho0-delta)^3 / (r_T (sqrt(eps)+delta)^2)``
      (the ``N(eps)`` of B.3).
    * Prop. 5 (no critical points in ``F_1(eps)``): ``k > k_1 = 2m(rho0-delta)^2 / delta^2`` (the table prints
      ``>=``; the proposition and B.5 ask for ``>``; :func:`provable_k` uses ``>``).  ``m = 0`` gives 0.

    :param rho0: workspace radius, > 0
    :param m: number of interior obstacles, >= 0
    :param r_T: target radius (``r_d`` in the tables), in ``(0, rho0)``
    :param delta: the ``delta`` of Assumption 2, in ``(0, rho0)``
    :param eps: the chosen ``eps`` (below the bounds of :func:`eps_upper_bounds`), > 0
    :return: ``{"prop3": k_min_3, "prop5": k_min_5}``
    :raises ValueError: on a non-finite, non-positive or out-of-range argument, naming it
    """
    rho0, m, r_T, delta = _check_common(rho0, m, r_T, delta)
    eps = _positive("eps", eps, "pick eps below the bounds of eps_upper_bounds()")
    return {"prop3": float(_k_prop3(rho0, m, r_T, delta, eps)), "prop5": float(_k_prop5(rho0, m, delta))}


def _provable_k(prop3: ArrayLike, prop5: ArrayLike) -> NDArray[np.int64]:
    k3 = np.ceil(np.asarray(prop3, dtype=np.float64))  # k >= N(eps)
    k5 = np.floor(np.asarray(prop5, dtype=np.float64)) + 1.0  # k > k_1
    return np.maximum(np.maximum(k3, k5), 1.0).astype(np.int64)


def provable_k(bounds: dict[str, float]) -> int:
    """The smallest integer ``k >= 1`` with ``k >= bounds["prop3"]`` and ``k > bounds["prop5"]``.

    :param bounds: the output of :func:`k_lower_bounds`
    :return: the provable integer ``k``
    """
    return int(_provable_k(bounds["prop3"], bounds["prop5"]))


# ============================================================================ empirical check


@dataclass(frozen=True)
class CriticalPoint:
    """One critical point of ``phi`` off the target sphere, classified by the Hessian of ``L``.

    ``kind`` is ``"minimum"`` (all eigenvalues > 0), ``"maximum"`` (all < 0), ``"saddle"`` (mixed) or
    ``"degenerate"`` (some ``|eigenvalue| < DEGENERATE_RTOL * max |eigenvalue|``).  The eigenvalues are those
    of :func:`navgame.core.navfn.hess_log_phihat`, whose signs equal those of ``hess phi`` there.
    """

    x: tuple[float, ...]
    kind: str
    index: int
    """Morse index: the number of negative eigenvalues."""
    eigenvalues: tuple[float, ...]
    phi: float
    in_target: bool
    """True for the critical point inside the target ball (the maximum near ``x_T``)."""

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly dictionary."""
        return {
            "x": list(self.x),
            "kind": self.kind,
            "index": self.index,
            "eigenvalues": list(self.eigenvalues),
            "phi": self.phi,
            "in_target": self.in_target,
        }


@dataclass(frozen=True)
class KCheck:
    """The critical points found at one ``k``."""

    k: float
    points: tuple[CriticalPoint, ...]
    index_sum: int
    """Sum of ``(-1)^index`` over the isolated critical points found."""
    index_sum_expected: int
    """What Poincare-Hopf demands (see :func:`expected_index_sum`); a mismatch means points were missed."""

    @property
    def spurious_minima(self) -> tuple[CriticalPoint, ...]:
        """Local minima other than the target sphere (degenerate points with no negative eigenvalue too)."""
        return tuple(
            p for p in self.points if p.kind == "minimum" or (p.kind == "degenerate" and p.index == 0)
        )

    @property
    def complete(self) -> bool:
        """The index sum matches Poincare-Hopf (necessary, not sufficient, for a complete search)."""
        return self.index_sum == self.index_sum_expected

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly dictionary."""
        kinds = [p.kind for p in self.points]
        return {
            "k": self.k,
            "n_minima": kinds.count("minimum"),
            "n_saddles": kinds.count("saddle"),
            "n_maxima": kinds.count("maximum"),
            "n_degenerate": kinds.count("degenerate"),
            "n_spurious_minima": len(self.spurious_minima),
            "index_sum": self.index_sum,
            "index_sum_expected": self.index_sum_expected,
            "complete": self.complete,
            "points": [p.to_dict() for p in self.points],
        }


@dataclass(frozen=True)
class EmpiricalResult:
    """Outcome of :func:`empirical_k`."""

    k_empirical: float | None
    """Smallest tested ``k`` with no spurious local minimum (``None`` if every tested ``k`` had one)."""
    k_stable: float | None
    """Smallest tested ``k`` such that no tested ``k' >= k`` has a spurious minimum (``None``: the largest
    tested ``k`` has one)."""
    checks: tuple[KCheck, ...]
    """One entry per tested ``k``, in increasing ``k``."""
    n_starts: int
    seed: int

    def check(self, k: float) -> KCheck:
        """The :class:`KCheck` of a tested ``k``."""
        for c in self.checks:
            if c.k == k:
                return c
        raise KeyError(f"k = {k} was not tested; tested: {[c.k for c in self.checks]}")

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly dictionary."""
        return {
            "k_empirical": self.k_empirical,
            "k_stable": self.k_stable,
            "n_starts": self.n_starts,
            "seed": self.seed,
            "checks": [c.to_dict() for c in self.checks],
        }


def default_k_values(k_max: float = 4096) -> list[int]:
    """``1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, ...`` (``2^i`` and ``3 * 2^i``) up to ``k_max``."""
    out: list[int] = [1]
    p = 2
    while p <= k_max:
        out.append(p)
        if p + p // 2 <= k_max:
            out.append(p + p // 2)
        p *= 2
    return [k for k in out if k <= k_max]


def expected_index_sum(n: int, m: int) -> int:
    """Sum of ``(-1)^index`` over the isolated critical points of a navigation-like ``phi`` on a sphere world.

    Poincare-Hopf on the free space ``F`` (``grad phi`` points out of ``F`` on its boundary, Prop. 2), with
    the target sphere a Morse-Bott minimum manifold contributing ``chi(S^(n-1))``: the isolated critical
    points (the maximum inside the target ball included) sum to ``chi(F) - chi(S^(n-1))``, i.e. ``1 - m`` for
    ``n = 2`` and ``m - 1`` for ``n = 3`` (``m`` saddles and the target-ball maximum when ``phi`` is a
    navigation function).
    """
    if n % 2 == 0:
        return 1 - m  # chi(F) = 1 - m, chi(S^{n-1}) = 0
    return (1 + m) - 2  # chi(F) = chi(dF)/2 = m + 1, chi(S^{n-1}) = 2


def _free(world: SphereWorld, x: FloatArray) -> NDArray[np.bool_]:
    """Open free space, off the target sphere."""
    dt = np.linalg.norm(x - world.target_center, axis=-1)
    return world.contains(x) & (np.abs(dt - world.target_radius) > 1e-12 * world.rho0)


def _unit_directions(n: int, count: int, rng: np.random.Generator) -> FloatArray:
    if n == 2:
        th = 2 * np.pi * (np.arange(count) + rng.uniform()) / count
        return np.stack([np.cos(th), np.sin(th)], axis=-1)
    v = rng.normal(size=(count, n))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _starts(world: SphereWorld, n_starts: int, rng: np.random.Generator) -> FloatArray:
    """Random points in free space, shells near each obstacle and the boundary, and the target center."""
    n, rho0 = world.n, world.rho0
    pts: list[FloatArray] = []
    need = n_starts  # uniform in the ball, rejection to free space
    while need > 0:
        v = rng.normal(size=(4 * need + 16, n))
        v /= np.linalg.norm(v, axis=-1, keepdims=True)
        cand = v * rho0 * rng.uniform(size=(v.shape[0], 1)) ** (1.0 / n)
        cand = cand[_free(world, cand)][:need]
        pts.append(cand)
        need -= cand.shape[0]
    # shells at geometric clearances around each obstacle: the critical points hug obstacles at large k
    per_shell = 16 if n == 2 else 32
    clearances = np.geomspace(1e-5, 0.5, 12)
    for j in range(world.m):
        rj = world.obstacle_radii[j]
        for c in clearances:
            pts.append(world.obstacle_centers[j] + rj * (1.0 + c) * _unit_directions(n, per_shell, rng))
    for c in clearances[::2]:
        pts.append(rho0 * (1.0 - 0.1 * c) * _unit_directions(n, per_shell, rng))
    pts.append(world.target_center[None, :] + 1e-3 * world.target_radius * _unit_directions(n, 2, rng))
    x = np.concatenate(pts, axis=0)
    return x[_free(world, x)]


@numba.njit(cache=True)
def _g_at(x, ki, oc, orad, tc, r_t, rho0, g):  # type: ignore[no-untyped-def]
    """``g = grad L`` at one point into ``g``; returns ``(||g||, scale, free)`` (``free``: open free space off
    the target sphere; ``scale``: the sum of the terms' magnitudes)."""
    n = x.shape[0]
    xx = 0.0
    dt2 = 0.0
    for a in range(n):
        xx += x[a] * x[a]
        v = x[a] - tc[a]
        dt2 += v * v
    xn = math.sqrt(xx)
    dt = math.sqrt(dt2)
    if not (xn < rho0) or not (abs(dt - r_t) > 1e-12 * rho0):
        return math.inf, math.inf, False
    b0 = (rho0 - xn) * (rho0 + xn)
    s = (dt - r_t) * (dt + r_t)
    for a in range(n):
        g[a] = 4.0 * (x[a] - tc[a]) / s + 2.0 * ki * x[a] / b0
    scale = 4.0 * dt / abs(s) + 2.0 * ki * xn / b0
    for j in range(orad.shape[0]):
        d2 = 0.0
        for a in range(n):
            v = x[a] - oc[j, a]
            d2 += v * v
        d = math.sqrt(d2)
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
def _h_at(x, ki, oc, orad, tc, r_t, rho0, H):  # type: ignore[no-untyped-def]
    """Hessian of ``L`` (the Jacobian of ``g``) at one free-space point into ``H``."""
    n = x.shape[0]
    xx = 0.0
    dt2 = 0.0
    for a in range(n):
        xx += x[a] * x[a]
        v = x[a] - tc[a]
        dt2 += v * v
    xn = math.sqrt(xx)
    dt = math.sqrt(dt2)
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
        d2 = 0.0
        for a in range(n):
            v = x[a] - oc[j, a]
            d2 += v * v
        d = math.sqrt(d2)
        bj = (d - orad[j]) * (d + orad[j])
        for a in range(n):
            for b in range(n):
                e = 1.0 if a == b else 0.0
                H[a, b] -= ki * (2.0 * e / bj - 4.0 * (x[a] - oc[j, a]) * (x[b] - oc[j, b]) / (bj * bj))


@numba.njit(cache=True)
def _solve(H, rhs, out, work):  # type: ignore[no-untyped-def]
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
def _newton_kernel(X, kinv, oc, orad, tc, r_t, rho0, max_iter, rtol, out_x, out_conv):  # type: ignore[no-untyped-def]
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


def _grad_L(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """``g = grad(log J - log(beta)/k)`` at points ``x`` (shape ``(N, n)``) via the kernel's own code; NaN
    outside the open free space (or on the target sphere)."""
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


def _hess_L(world: SphereWorld, x: ArrayLike, k: float) -> FloatArray:
    """The kernel's Hessian of ``L`` at free-space points ``x`` (shape ``(N, n)``)."""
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


def _newton(
    world: SphereWorld, x0: FloatArray, kinv: FloatArray, max_iter: int = 60, rtol: float = 1e-11
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Damped Newton on ``g = grad L`` from each start (one ``k`` per start); final points, converged mask.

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


def _classify(world: SphereWorld, x: FloatArray, k: float) -> list[CriticalPoint]:
    if x.shape[0] == 0:
        return []
    lam = np.linalg.eigvalsh(hess_log_phihat(world, x, k))
    ph = evaluate(world, x, k).phi
    dt = np.linalg.norm(x - world.target_center, axis=-1)
    out: list[CriticalPoint] = []
    for p in range(x.shape[0]):
        ev = lam[p]
        tiny = DEGENERATE_RTOL * np.abs(ev).max()
        index = int((ev < -tiny).sum())
        if np.any(np.abs(ev) <= tiny):
            kind = "degenerate"
        elif index == 0:
            kind = "minimum"
        elif index == world.n:
            kind = "maximum"
        else:
            kind = "saddle"
        out.append(
            CriticalPoint(
                x=tuple(float(v) for v in x[p]),
                kind=kind,
                index=index,
                eigenvalues=tuple(float(v) for v in ev),
                phi=float(ph[p]),
                in_target=bool(dt[p] < world.target_radius),
            )
        )
    return out


def _dedup(x: FloatArray, tol: float) -> FloatArray:
    reps: list[FloatArray] = []
    for p in x:
        if not reps or np.min(np.linalg.norm(np.asarray(reps) - p, axis=-1)) > tol:
            reps.append(p)
    return np.asarray(reps).reshape(-1, x.shape[-1])


def _unbatched(world: SphereWorld, who: str) -> None:
    if world.batch_shape:
        raise ValueError(
            f"{who} takes one unbatched world, got batch shape {world.batch_shape}; pass world[i] for each i"
        )


def _check_ks(k_values: Sequence[float]) -> list[float]:
    ks = sorted({float(k) for k in k_values})
    if not ks:
        raise ValueError("k_values is empty; pass at least one k >= 1")
    if not all(math.isfinite(k) and k >= 1.0 for k in ks):
        raise ValueError(f"every k must be a finite number >= 1, got {ks}")
    return ks


def _find_critical_points(
    world: SphereWorld, ks: list[float], n_starts: int, seed: int, starts: ArrayLike | None
) -> list[KCheck]:
    if n_starts < 0:
        raise ValueError(f"n_starts must be >= 0, got {n_starts}")
    rng = np.random.default_rng(seed)
    x0 = _starts(world, n_starts, rng)
    if starts is not None:
        extra = np.asarray(starts, dtype=np.float64).reshape(-1, world.n)
        x0 = np.concatenate([x0, extra[_free(world, extra)]], axis=0)
    P = x0.shape[0]
    # every start at every k in one vectorized Newton run
    kinv = np.repeat(1.0 / np.asarray(ks), P)
    x, conv = _newton(world, np.tile(x0, (len(ks), 1)), kinv)
    good = conv & _free(world, x)
    expected = expected_index_sum(world.n, world.m)
    out: list[KCheck] = []
    for i, k in enumerate(ks):
        sl = slice(i * P, (i + 1) * P)
        xk = _dedup(x[sl][good[sl]], 1e-7 * world.rho0)
        pts = sorted(_classify(world, xk, k), key=lambda p: p.phi)
        index_sum = sum((-1) ** p.index for p in pts if p.kind != "degenerate")
        out.append(KCheck(k, tuple(pts), int(index_sum), expected))
    return out


def critical_points(
    world: SphereWorld,
    k: float,
    *,
    n_starts: int = 256,
    seed: int = 0,
    starts: ArrayLike | None = None,
) -> KCheck:
    """Critical points of ``phi`` off the target sphere at one ``k``, found numerically and classified.

    Zeros of ``g = grad(log J - log(beta)/k)`` (the direction of ``grad phi``; its zeros off the target
    sphere are the critical points of ``phi``) are sought by damped Newton from ``n_starts`` random
    free-space points, shells of points at clearances ``1e-5 .. 0.5`` obstacle radii around each obstacle,
    points near the workspace boundary and near the target center (plus ``starts``).  Converged points in
    the free space are deduplicated and classified by the eigenvalues of
    :func:`navgame.core.navfn.hess_log_phihat`.

    :param world: one unbatched sphere world (``n = 2`` or ``3``)
    :param k: the tuning parameter, >= 1
    :param n_starts: number of random starts (the structured starts come on top)
    :param seed: seed of the random starts
    :param starts: extra start points, shape ``(P, n)``
    :return: a :class:`KCheck`, points sorted by ``phi``
    """
    _unbatched(world, "critical_points")
    return _find_critical_points(world, _check_ks([k]), n_starts, seed, starts)[0]


def empirical_k(
    world: SphereWorld,
    k_values: Sequence[float] | None = None,
    *,
    n_starts: int = 256,
    seed: int = 0,
    k_max: float = 4096,
) -> EmpiricalResult:
    """The smallest ``k`` (of a list) for which ``phi`` has no spurious local minimum, found numerically.

    Every ``k`` of the list is tested (all at once, in one vectorized Newton run) with the search of
    :func:`critical_points`; a *spurious* minimum is a local minimum other than the target sphere.  The
    answer need not be monotone in ``k``: a minimum can disappear and reappear (three obstacles in a row
    show it), hence both ``k_empirical`` (smallest tested ``k`` without one) and ``k_stable`` (smallest tested
    ``k`` from which no larger tested ``k`` has one).  This is evidence, not proof: a search can miss points
    (each :class:`KCheck` reports the Poincare-Hopf index sum as a check).

    :param world: one unbatched sphere world (``n = 2`` or ``3``)
    :param k_values: the ``k`` to test (default :func:`default_k_values` up to ``k_max``)
    :param n_starts: random starts per ``k`` (structured starts come on top; the same starts for every ``k``)
    :param seed: seed of the random starts
    :param k_max: largest default ``k`` (ignored when ``k_values`` is given)
    :return: an :class:`EmpiricalResult`
    """
    _unbatched(world, "empirical_k")
    ks = _check_ks(default_k_values(k_max) if k_values is None else k_values)
    checks = _find_critical_points(world, ks, n_starts, seed, None)
    bad = [bool(c.spurious_minima) for c in checks]
    k_emp = next((c.k for c, b in zip(checks, bad) if not b), None)
    k_stable: float | None = None
    for c, b in zip(reversed(checks), reversed(bad)):
        if b:
            break
        k_stable = c.k
    return EmpiricalResult(k_emp, k_stable, tuple(checks), n_starts, seed)


# ============================================================================ certificate


def _finite_or_none(v: float) -> float | None:
    return v if math.isfinite(v) else None


@dataclass(frozen=True)
class Certificate:
    """What :func:`certify` found for one world.  ``to_dict()`` gives JSON (``None`` stands for ``inf``)."""

    world: SphereWorld
    n: int
    m: int
    min_gap: float
    min_gap_pair: str
    zeta: float | None
    """The ``zeta`` of B.6 used (at the chosen ``eps``); ``None`` when ``m <= 1`` (Prop. 6 does not bind)."""
    zeta_source: str
    delta: float
    eps: float
    eps_bounds: dict[str, float]
    """Upper bounds on ``eps`` at the chosen ``delta``: ``prop4``, ``prop6`` (Table 1), ``assumption2``."""
    eps_binding: str
    k_bounds: dict[str, float]
    """Lower bounds on ``k`` at the chosen ``delta`` and ``eps`` (Table 2)."""
    k_binding: str
    k_provable: int
    separation: float
    """``delta + sqrt(eps)``, at most ``min_gap`` (Assumption 2)."""
    n_delta: int
    empirical: EmpiricalResult | None = field(default=None)

    @property
    def k_empirical(self) -> float | None:
        """Smallest tested ``k`` without a spurious minimum, if the empirical check ran."""
        return None if self.empirical is None else self.empirical.k_empirical

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly dictionary (non-finite bounds become ``None``)."""
        return {
            "world": self.world.to_dict(),
            "n": self.n,
            "m": self.m,
            "min_gap": self.min_gap,
            "min_gap_pair": self.min_gap_pair,
            "zeta": self.zeta,
            "zeta_source": self.zeta_source,
            "delta": self.delta,
            "eps": self.eps,
            "separation": self.separation,
            "eps_bounds": {k: _finite_or_none(v) for k, v in self.eps_bounds.items()},
            "eps_binding": self.eps_binding,
            "k_bounds": {k: _finite_or_none(v) for k, v in self.k_bounds.items()},
            "k_binding": self.k_binding,
            "k_provable": self.k_provable,
            "k_empirical": self.k_empirical,
            "n_delta": self.n_delta,
            "empirical": None if self.empirical is None else self.empirical.to_dict(),
        }

    def summary(self) -> str:
        """A few human-readable lines (what the CLI prints)."""
        f = lambda v: "inf" if not math.isfinite(v) else f"{v:.6g}"  # noqa: E731
        lines = [
            f"sphere world: n = {self.n}, m = {self.m}, smallest gap {self.min_gap:.6g} ({self.min_gap_pair})",
            f"delta = {self.delta:.6g}, eps = {self.eps:.6g} (delta + sqrt(eps) = {self.separation:.6g})",
            "eps bounds: "
            + ", ".join(f"{k} {f(v)}" for k, v in self.eps_bounds.items())
            + f"; binding: {self.eps_binding}",
            "k bounds: "
            + ", ".join(f"{k} {f(v)}" for k, v in self.k_bounds.items())
            + f"; binding: {self.k_binding}",
            f"zeta = {'-' if self.zeta is None else f'{self.zeta:.6g}'} ({self.zeta_source})",
            f"provable k (Tables 1-2): {self.k_provable}",
        ]
        if self.empirical is not None:
            e = self.empirical
            tested = f"{len(e.checks)} values of k in [{e.checks[0].k:g}, {e.checks[-1].k:g}]"
            incomplete = [c.k for c in e.checks if not c.complete]
            lines.append(
                f"empirical k (no spurious minimum found): {e.k_empirical}, stable from {e.k_stable} "
                f"({tested}; index-sum mismatch at k = {incomplete or 'none'})"
            )
        return "\n".join(lines)


_EPS_SAFETY = 1.0 - 1e-9


def _choose_eps(
    world: SphereWorld, eps4: FloatArray, cap: FloatArray, zeta: float | None
) -> tuple[FloatArray, FloatArray, Callable[[FloatArray], FloatArray] | None, str]:
    """``eps`` strictly below ``eps4``, ``cap`` and the Prop. 6 bound, per ``delta``; see :func:`certify`.

    Returns ``(eps, eps6 at eps, zeta as a function of eps or None, description of zeta)``.
    """
    m, rho0, r_T = world.m, world.rho0, world.target_radius
    if zeta is not None:
        z = _check_zeta(zeta)
    if m <= 1:
        eps6 = np.full(eps4.shape, math.inf)
        return _EPS_SAFETY * np.minimum(eps4, cap), eps6, None, "not needed (m <= 1: Prop. 6 is vacuous)"
    if zeta is not None:
        eps6 = _eps_prop6(rho0, m, np.full(eps4.shape, z))
        return (
            _EPS_SAFETY * np.minimum(np.minimum(eps4, cap), eps6),
            eps6,
            lambda e: np.full(e.shape, z),
            "given",
        )
    d_ot = np.linalg.norm(world.obstacle_centers - world.target_center, axis=-1)
    radii2 = world.obstacle_radii**2

    def zeta_of(e: FloatArray) -> FloatArray:
        # inf of ||x - x_T|| over the shells rho_j^2 < ||x - o_j||^2 < rho_j^2 + e
        return r_T / np.min(d_ot[None, :] - np.sqrt(radii2[None, :] + e[:, None]), axis=1)

    hi0 = np.minimum(eps4, cap)
    # the largest e <= hi0 with e <= eps6(zeta(e)): eps6(zeta(e)) - e falls as e grows, so bisect
    ok_hi = hi0 <= _eps_prop6(rho0, m, zeta_of(hi0))
    lo, hi = np.zeros_like(hi0), hi0.copy()
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        ok = mid <= _eps_prop6(rho0, m, zeta_of(mid))
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    eps = _EPS_SAFETY * np.where(ok_hi, hi0, lo)
    source = "r_T / inf_{B_j(eps)} ||x - x_T|| (B.6) ~ r_T / (r_T + smallest obstacle-target gap)"
    return eps, _eps_prop6(rho0, m, zeta_of(eps)), zeta_of, source


def certify(
    world: SphereWorld,
    *,
    zeta: float | None = None,
    n_delta: int = 2000,
    empirical: bool = True,
    k_max_empirical: float = 4096,
    n_starts: int = 256,
    seed: int = 0,
) -> Certificate:
    """The smallest provable ``k`` for one world (Tables 1-2, optimised over ``delta``), and an empirical one.

    Steps:

    1. ``g = world.min_gap()``; Assumption 2 needs ``delta + sqrt(eps) <= g``.
    2. For each ``delta`` of a grid in ``(0, g)`` (``n_delta`` values, half log-spaced from ``1e-6 g``, half
       linear), ``eps = (1 - 1e-9) * min(eps_prop4, eps_prop6, (g - delta)^2)`` (strictly below every bound).
    3. ``k = max(ceil(prop3), floor(prop5) + 1)`` (Prop. 3 asks ``k >= N(eps)``, Prop. 5 ``k > k_1``); the
       ``delta`` giving the smallest ``k`` is kept (ties: the smaller real-valued bound).

    ``zeta`` (B.6: ``r_T = zeta * inf ||x_c - x_T||`` over the obstacle neighbourhoods ``B_j(eps)``): when
    not given, ``zeta(eps) = r_T / min_j (||o_j - x_T|| - sqrt(rho_j^2 + eps))``, the exact infimum over the
    shells ``B_j(eps)``; as ``eps -> 0`` it is ``r_T / (r_T + smallest obstacle-target gap)``.  Because it
    grows with ``eps`` while the Prop. 6 bound falls with it, ``eps`` is the largest value below
    ``eps_prop6(zeta(eps))`` (bisection), so the chosen pair is self-consistent.

    :param world: one unbatched, valid sphere world
    :param zeta: the ``zeta`` of B.6 in ``(0, 1)``; ``None`` for the choice above
    :param n_delta: number of ``delta`` values searched
    :param empirical: also run :func:`empirical_k` (up to ``k_max_empirical``)
    :param k_max_empirical: largest ``k`` of the empirical check
    :param n_starts: random starts of the empirical check
    :param seed: seed of the empirical check
    :return: a :class:`Certificate`
    :raises ValueError: for a batched world, a bad ``zeta`` or ``n_delta``
    """
    _unbatched(world, "certify")
    if n_delta < 2:
        raise ValueError(f"n_delta must be >= 2, got {n_delta}")
    m, n, rho0, r_T = world.m, world.n, world.rho0, world.target_radius
    gaps, names = world.gaps()
    p_min = int(np.argmin(gaps))
    g = float(gaps[p_min])
    if not g > 0:
        raise ValueError(
            f"world is not valid: {names[p_min]} gap is {g}; no delta > 0 satisfies Assumption 2"
        )
    n_log = n_delta // 2
    deltas = np.unique(
        np.concatenate(
            [g * np.geomspace(1e-6, 1.0, n_log + 1)[:-1], np.linspace(0, g, n_delta - n_log + 1)[1:-1]]
        )
    )
    deltas = deltas[(deltas > 0) & (deltas < g) & (deltas < rho0)]

    eps4 = _eps_prop4(rho0, m, r_T, deltas)
    cap = (g - deltas) ** 2
    eps, eps6, zeta_of, zeta_source = _choose_eps(world, eps4, cap, zeta)

    k3 = _k_prop3(rho0, m, r_T, deltas, eps)
    k5 = _k_prop5(rho0, m, deltas)
    ks = _provable_k(k3, k5)
    real = np.maximum(k3, k5)
    best = int(np.lexsort((real, ks))[0])

    delta = float(deltas[best])
    e = float(eps[best])
    eps_bounds = {"prop4": float(eps4[best]), "prop6": float(eps6[best]), "assumption2": float(cap[best])}
    eps_binding = min(eps_bounds, key=lambda key: eps_bounds[key])
    k_bounds = {"prop3": float(k3[best]), "prop5": float(k5[best])}
    k3i = int(_provable_k(k3[best], 0.0))
    k5i = int(_provable_k(0.0, k5[best]))
    k_binding = "prop3" if k3i >= k5i else "prop5"
    zeta_used = None if zeta_of is None else float(zeta_of(np.array([e]))[0])
    emp = empirical_k(world, n_starts=n_starts, seed=seed, k_max=k_max_empirical) if empirical else None
    return Certificate(
        world=world,
        n=n,
        m=m,
        min_gap=g,
        min_gap_pair=names[p_min],
        zeta=zeta_used,
        zeta_source=zeta_source,
        delta=delta,
        eps=e,
        eps_bounds=eps_bounds,
        eps_binding=eps_binding,
        k_bounds=k_bounds,
        k_binding=k_binding,
        k_provable=int(ks[best]),
        separation=delta + math.sqrt(e),
        n_delta=int(deltas.size),
        empirical=emp,
    )


# ============================================================================ command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame certify``."""
    p.add_argument(
        "source",
        nargs="?",
        metavar="SCENARIO_OR_FILE",
        help="a scenario name (`navgame scenarios` lists them) or a JSON file of a world (SphereWorld.to_dict "
        "keys); default fig4",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--scenario",
        default=None,
        help="certify a scenario's nominal start world (default fig4; `navgame scenarios` lists them)",
    )
    src.add_argument(
        "--world",
        help="a world as JSON (SphereWorld.to_dict keys) or the path of a JSON file holding one",
    )
    p.add_argument("--seed", type=int, default=0, help="start seed for scenarios without a nominal start")
    p.add_argument("--zeta", type=float, default=None, help="zeta of B.6 in (0, 1); default: from the world")
    p.add_argument("--no-empirical", action="store_true", help="skip the numerical critical-point check")
    p.add_argument("--k-max", type=float, default=4096, help="largest k of the empirical check")
    p.add_argument("--n-starts", type=int, default=256, help="random starts per k of the empirical check")
    p.add_argument(
        "--json",
        metavar="PATH",
        nargs="?",
        const="-",
        help="also write the certificate(s) as JSON (no PATH: stdout)",
    )
    p.add_argument(
        "--plot", metavar="PNG", help="draw phi's contours and the critical points found (2-D worlds)"
    )
    p.add_argument("--plot-k", type=float, default=None, help="k of the --plot picture (default: provable k)")


def _cli_world(args: argparse.Namespace) -> tuple[str, SphereWorld]:
    from navgame.game import scenarios

    source = getattr(args, "source", None)
    if source and (args.world or args.scenario):
        raise ValueError("give the world either as SCENARIO_OR_FILE or with --scenario/--world, not both")
    if source and source not in scenarios.names():
        args.world = source
    elif source:
        args.scenario = source
    if args.world:
        text = args.world
        if not text.lstrip().startswith("{"):
            try:
                with open(text, encoding="utf-8") as fh:
                    text = fh.read()
            except FileNotFoundError:
                raise FileNotFoundError(
                    f"{text!r} is neither a scenario ({', '.join(scenarios.names())}) nor a world JSON file"
                ) from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"the world JSON is malformed ({exc}); expected SphereWorld.to_dict keys"
            ) from exc
        if not isinstance(data, dict):
            raise ValueError("the world JSON must be an object with SphereWorld.to_dict keys")
        return "world", SphereWorld.from_dict(data)

    sc = scenarios.make(args.scenario or "fig4")
    p = sc.params
    if sc.obstacles is not None and sc.target is not None:
        obst, targ = np.asarray(sc.obstacles, np.float64).reshape(p.m, p.n), np.asarray(sc.target, np.float64)
    else:
        _, o, t = sc.sample_start([args.seed])
        obst, targ = o[0], t[0]
    radii = np.asarray(p.obstacle_radii, np.float64)
    return f"scenario {sc.name}", SphereWorld(p.rho0, obst, radii, targ, p.target_radius)


def run(args: argparse.Namespace) -> int:
    """``navgame certify``: print the certificate; the world scaled to ``rho0 = 1`` too when ``rho0 != 1``.

    The bounds are not scale-invariant (nor is ``phi``; the simulator evaluates ``phi`` on the world scaled
    to ``rho0 = 1``), so for ``rho0 != 1`` both are reported and the empirical check runs on the scaled
    world, the one the controller uses.
    """
    what, world = _cli_world(args)
    kw: dict[str, Any] = {"zeta": args.zeta, "k_max_empirical": args.k_max, "n_starts": args.n_starts}
    certs: dict[str, Certificate] = {}
    if world.rho0 != 1.0:
        r0 = world.rho0
        scaled = SphereWorld(
            1.0, world.obstacle_centers / r0, world.obstacle_radii / r0, world.target_center / r0,
            world.target_radius / r0,
        )  # fmt: skip
        certs[f"{what}, own units (rho0 = {r0:g})"] = certify(world, empirical=False, **kw)
        certs[f"{what}, scaled to rho0 = 1"] = certify(scaled, empirical=not args.no_empirical, **kw)
    else:
        certs[what] = certify(world, empirical=not args.no_empirical, **kw)
    for title, cert in certs.items():
        print(f"== {title}")
        print(cert.summary())
    if getattr(args, "plot", None):
        title, cert = list(certs.items())[-1]
        k_plot = float(args.plot_k) if args.plot_k else float(cert.k_provable)
        plot_certificate(cert, k_plot, args.plot, title=title)
        print(f"wrote {args.plot}")
    if args.json:
        text = json.dumps({t: c.to_dict() for t, c in certs.items()}, indent=2, allow_nan=False)
        if args.json == "-":
            print(text)
        else:
            with open(args.json, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
    return 0


def plot_certificate(cert: Certificate, k: float, path: str, *, title: str = "", grid: int = 400) -> None:
    """Contours of phi (2-D world of ``cert``) at ``k`` with its critical points off the target sphere
    (found by :func:`critical_points`: saddles x, spurious minima v, maxima ^)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from navgame.core.navfn import phi as phi_fn

    world = cert.world
    if world.n != 2:
        raise ValueError("--plot draws 2-D worlds only")
    r0 = world.rho0
    xs = np.linspace(-r0, r0, grid)
    X, Y = np.meshgrid(xs, xs)
    P = phi_fn(world, np.stack([X, Y], axis=-1), k)
    fig, ax = plt.subplots(figsize=(6, 6))
    levels = np.linspace(0, 1, 21)
    cs = ax.contourf(X, Y, np.where(np.isnan(P), np.nan, P), levels=levels, cmap="viridis")
    ax.contour(X, Y, P, levels=levels, colors="k", linewidths=0.3)
    fig.colorbar(cs, ax=ax, shrink=0.8, label=r"$\varphi$")
    ax.add_patch(plt.Circle((0, 0), r0, fill=False, lw=2, color="k"))
    for c, r in zip(world.obstacle_centers, world.obstacle_radii):
        ax.add_patch(plt.Circle(tuple(c), r, color="0.35"))
    ax.add_patch(
        plt.Circle(tuple(world.target_center), world.target_radius, fill=False, lw=2, color="tab:red")
    )
    chk = critical_points(world, k)
    marks = {"saddle": ("x", "w"), "minimum": ("v", "tab:orange"), "maximum": ("^", "tab:pink")}
    for pt in chk.points:
        if pt.in_target:
            continue
        mk, col = marks.get(pt.kind, ("o", "w"))
        ax.plot(pt.x[0], pt.x[1], mk, color=col, ms=9, mec="k", label=pt.kind)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        uniq = dict(zip(labels, handles))
        ax.legend(
            list(uniq.values()), list(uniq.keys()), loc="lower right", fontsize=8, title="critical points"
        )
    ax.set_title(
        f"phi at k = {k:g}; provable k = {cert.k_provable}" + (f"\n{title}" if title else ""), fontsize=9
    )
    ax.set_aspect("equal")
    ax.set_xlim(-1.05 * r0, 1.05 * r0)
    ax.set_ylim(-1.05 * r0, 1.05 * r0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
