"""The critical points of ``phi`` found numerically, classified by the Hessian, and an empirical ``k``.

The bounds of Tables 1-2 (:mod:`navgame.certify.bounds`) are very conservative: for a two-obstacle planar
world Table 2 asks for ``k`` in the hundreds or thousands, while the critical points of ``phi`` computed
numerically show no spurious local minimum from ``k`` of 1 to a few on.  This module finds them: damped
Newton on ``grad L = 0`` (:mod:`navgame.certify.newton`) from many starts, then classification.

==============================  ===================================================================================
name                            what it is
==============================  ===================================================================================
:func:`critical_points`         the critical points of ``phi`` at one ``k``: a :class:`KCheck`
:func:`empirical_k`             critical points for a list of ``k``, classified by the Hessian; the smallest ``k``
                                without a spurious local minimum: an :class:`EmpiricalResult`
:func:`default_k_values`        the ``k`` tested by default: ``1, 2, 3, 4, 6, 8, 12, ...``
:func:`expected_index_sum`      what Poincare-Hopf demands of the index sum (a completeness check)
:func:`require_unbatched`       the check that a world is one unbatched world, with an error naming the fix
:class:`CriticalPoint`          one critical point: position, kind, Morse index, eigenvalues, ``phi``
==============================  ===================================================================================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navgame.certify.newton import newton
from navgame.core.navfn import evaluate, hess_log_phihat
from navgame.core.world import SphereWorld

__all__ = [
    "DEGENERATE_RTOL",
    "CriticalPoint",
    "EmpiricalResult",
    "KCheck",
    "critical_points",
    "default_k_values",
    "empirical_k",
    "expected_index_sum",
    "require_unbatched",
]

FloatArray = NDArray[np.float64]

#: Relative eigenvalue size below which a critical point is called degenerate.
DEGENERATE_RTOL = 1e-8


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


def require_unbatched(world: SphereWorld, who: str) -> None:
    """Raise ``ValueError`` unless ``world`` is one unbatched world (``who``: the function, for the message)."""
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
    x, conv = newton(world, np.tile(x0, (len(ks), 1)), kinv)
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
    require_unbatched(world, "critical_points")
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
    require_unbatched(world, "empirical_k")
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
