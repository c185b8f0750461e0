r"""Tables 1-2 of the paper: upper bounds on ``eps``, lower bounds on ``k``, the provable ``k``.

The design process of Section 3.3 picks the proximity parameter ``eps`` below every upper bound of
Table 1, then the tuning parameter ``k`` above every lower bound of Table 2 (evaluated at that ``eps``).
The bounds come from worst-case estimates (Appendix B.3-B.6) and are very conservative.

=============================  ================================================================================
function                       what it returns
=============================  ================================================================================
:func:`eps_upper_bounds`       Table 1: ``{"prop4": ..., "prop6": ...}`` (upper bounds on ``eps``), checked input
:func:`k_lower_bounds`         Table 2: ``{"prop3": ..., "prop5": ...}`` (lower bounds on ``k``), checked input
:func:`provable_k`             the smallest integer ``k`` meeting Table 2 (``>=`` for Prop. 3, ``>`` for Prop. 5)
:func:`eps_prop4`, ...         the same bounds vectorized over ``delta`` (or ``zeta``), input not checked:
                               :func:`eps_prop6`, :func:`k_prop3`, :func:`k_prop5`, :func:`provable_k_array`
:func:`delta_grid`             the ``delta`` values :func:`navgame.certify.certify` searches
:func:`choose_eps`             per ``delta``, an ``eps`` strictly below Table 1 and Assumption 2
=============================  ================================================================================

Notation: ``r_d`` in the tables is the target radius ``r_T``; ``m`` is the number of interior obstacles;
``delta`` and ``eps`` are those of Assumption 2 (every pair of boundaries at least ``delta + sqrt(eps)``
apart).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.core.world import SphereWorld

__all__ = [
    "EPS_SAFETY",
    "choose_eps",
    "delta_grid",
    "eps_prop4",
    "eps_prop6",
    "eps_upper_bounds",
    "k_lower_bounds",
    "k_prop3",
    "k_prop5",
    "provable_k",
    "provable_k_array",
]

FloatArray = NDArray[np.float64]

EPS_SAFETY = 1.0 - 1e-9
"""Factor putting the chosen ``eps`` strictly below its bounds."""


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


def eps_prop4(rho0: float, m: int, r_T: float, delta: ArrayLike) -> FloatArray:
    """Prop. 4 bound of Table 1, vectorized over ``delta``; see :func:`eps_upper_bounds` (which checks input).

    ``m = 0`` gives ``inf``.
    """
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


def eps_prop6(rho0: float, m: int, zeta: ArrayLike) -> FloatArray:
    """Prop. 6 bound of Table 1, vectorized over ``zeta``; see :func:`eps_upper_bounds` (which checks input).

    ``m <= 1`` gives ``inf``.
    """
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
    return {"prop4": float(eps_prop4(rho0, m, r_T, delta)), "prop6": float(eps_prop6(rho0, m, z))}


# ============================================================================ Table 2


def k_prop3(rho0: float, m: int, r_T: float, delta: ArrayLike, eps: ArrayLike) -> FloatArray:
    """Prop. 3 bound of Table 2, vectorized over ``delta`` and ``eps``; see :func:`k_lower_bounds`."""
    d = np.asarray(delta, dtype=np.float64)
    return 2.0 * (2 * m + 1) * (rho0 - d) ** 3 / (r_T * (np.sqrt(eps) + d) ** 2)


def k_prop5(rho0: float, m: int, delta: ArrayLike) -> FloatArray:
    """Prop. 5 bound of Table 2, vectorized over ``delta``; see :func:`k_lower_bounds`."""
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
    return {"prop3": float(k_prop3(rho0, m, r_T, delta, eps)), "prop5": float(k_prop5(rho0, m, delta))}


def provable_k_array(prop3: ArrayLike, prop5: ArrayLike) -> NDArray[np.int64]:
    """:func:`provable_k` vectorized: ``max(ceil(prop3), floor(prop5) + 1, 1)`` elementwise, as integers."""
    k3 = np.ceil(np.asarray(prop3, dtype=np.float64))  # k >= N(eps)
    k5 = np.floor(np.asarray(prop5, dtype=np.float64)) + 1.0  # k > k_1
    return np.maximum(np.maximum(k3, k5), 1.0).astype(np.int64)


def provable_k(bounds: dict[str, float]) -> int:
    """The smallest integer ``k >= 1`` with ``k >= bounds["prop3"]`` and ``k > bounds["prop5"]``.

    :param bounds: the output of :func:`k_lower_bounds`
    :return: the provable integer ``k``
    """
    return int(provable_k_array(bounds["prop3"], bounds["prop5"]))


# ============================================================================ choosing delta and eps


def delta_grid(g: float, n_delta: int, rho0: float) -> FloatArray:
    """The ``delta`` values searched in ``(0, min(g, rho0))``: ``n_delta // 2`` log-spaced from ``1e-6 g``,
    the rest linear, sorted and unique.

    :param g: the world's smallest boundary-to-boundary gap, > 0
    :param n_delta: number of values (before removing duplicates and those out of range), >= 2
    :param rho0: workspace radius
    """
    n_log = n_delta // 2
    deltas = np.unique(
        np.concatenate(
            [g * np.geomspace(1e-6, 1.0, n_log + 1)[:-1], np.linspace(0, g, n_delta - n_log + 1)[1:-1]]
        )
    )
    return deltas[(deltas > 0) & (deltas < g) & (deltas < rho0)]


def choose_eps(
    world: SphereWorld, eps4: FloatArray, cap: FloatArray, zeta: float | None
) -> tuple[FloatArray, FloatArray, Callable[[FloatArray], FloatArray] | None, str]:
    """``eps`` strictly below ``eps4``, ``cap`` and the Prop. 6 bound, per ``delta``; see
    :func:`navgame.certify.certify`.

    :param world: one unbatched sphere world
    :param eps4: the Prop. 4 bound at each ``delta`` (:func:`eps_prop4`)
    :param cap: the Assumption 2 bound ``(g - delta)^2`` at each ``delta``
    :param zeta: the ``zeta`` of B.6 in ``(0, 1)``, or ``None``: ``zeta(eps)``, the exact infimum over the
        shells ``B_j(eps)``, with ``eps`` self-consistent (bisection)
    :return: ``(eps, eps6 at eps, zeta as a function of eps or None, description of zeta)``
    :raises ValueError: for a ``zeta`` outside ``(0, 1)``
    """
    m, rho0, r_T = world.m, world.rho0, world.target_radius
    if zeta is not None:
        z = _check_zeta(zeta)
    if m <= 1:
        eps6 = np.full(eps4.shape, math.inf)
        return EPS_SAFETY * np.minimum(eps4, cap), eps6, None, "not needed (m <= 1: Prop. 6 is vacuous)"
    if zeta is not None:
        eps6 = eps_prop6(rho0, m, np.full(eps4.shape, z))
        return (
            EPS_SAFETY * np.minimum(np.minimum(eps4, cap), eps6),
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
    ok_hi = hi0 <= eps_prop6(rho0, m, zeta_of(hi0))
    lo, hi = np.zeros_like(hi0), hi0.copy()
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        ok = mid <= eps_prop6(rho0, m, zeta_of(mid))
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    eps = EPS_SAFETY * np.where(ok_hi, hi0, lo)
    source = "r_T / inf_{B_j(eps)} ||x - x_T|| (B.6) ~ r_T / (r_T + smallest obstacle-target gap)"
    return eps, eps_prop6(rho0, m, zeta_of(eps)), zeta_of, source
