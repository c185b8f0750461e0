"""The tuning certificate of one world: the smallest provable ``k`` (Tables 1-2, optimised over ``delta``) and
the empirical check of its critical points.

=====================  ==========================================================================================
name                   what it is
=====================  ==========================================================================================
:func:`certify`        the ``delta`` giving the smallest provable ``k`` for one world, and the empirical check
:class:`Certificate`   what :func:`certify` found: bounds, the chosen ``delta`` and ``eps``, provable and
                       empirical ``k``; ``summary()`` (what ``navgame certify`` prints) and ``to_dict()`` (JSON)
=====================  ==========================================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from navgame.certify.bounds import choose_eps, delta_grid, eps_prop4, k_prop3, k_prop5, provable_k_array
from navgame.certify.critical_points import EmpiricalResult, empirical_k, require_unbatched
from navgame.core.world import SphereWorld

__all__ = ["Certificate", "certify"]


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
       linear: :func:`~navgame.certify.bounds.delta_grid`), ``eps = (1 - 1e-9) * min(eps_prop4, eps_prop6,
       (g - delta)^2)`` (strictly below every bound: :func:`~navgame.certify.bounds.choose_eps`).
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
    require_unbatched(world, "certify")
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
    deltas = delta_grid(g, n_delta, rho0)

    eps4 = eps_prop4(rho0, m, r_T, deltas)
    cap = (g - deltas) ** 2
    eps, eps6, zeta_of, zeta_source = choose_eps(world, eps4, cap, zeta)

    k3 = k_prop3(rho0, m, r_T, deltas, eps)
    k5 = k_prop5(rho0, m, deltas)
    ks = provable_k_array(k3, k5)
    real = np.maximum(k3, k5)
    best = int(np.lexsort((real, ks))[0])

    delta = float(deltas[best])
    e = float(eps[best])
    eps_bounds = {"prop4": float(eps4[best]), "prop6": float(eps6[best]), "assumption2": float(cap[best])}
    eps_binding = min(eps_bounds, key=lambda key: eps_bounds[key])
    k_bounds = {"prop3": float(k3[best]), "prop5": float(k5[best])}
    k3i = int(provable_k_array(k3[best], 0.0))
    k5i = int(provable_k_array(0.0, k5[best]))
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
