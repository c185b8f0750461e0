"""Choosing ``eps`` and ``k``: the paper's Tables 1-2, a provable ``k``, and an empirical check.

The design process of Section 3.3 picks the proximity parameter ``eps`` below every upper bound of Table 1,
then the tuning parameter ``k`` above every lower bound of Table 2 (evaluated at that ``eps``).  The bounds
are worst-case estimates (Appendix B.3-B.6) and very conservative; the critical points of ``phi`` computed
numerically show how small ``k`` can really be.  ``navgame certify`` (:mod:`navgame.cli.certify`) prints both
for a scenario or a world; :mod:`navgame.viz.certificate` draws them.

======================================  =====================================================================
module                                  what it holds
======================================  =====================================================================
:mod:`navgame.certify.bounds`           Table 1 (:func:`eps_upper_bounds`), Table 2 (:func:`k_lower_bounds`),
                                        :func:`provable_k`; the vectorized bounds :func:`certify` searches
:mod:`navgame.certify.newton`           numba kernels: ``grad L``, ``hess L``, Newton on ``grad L = 0``
:mod:`navgame.certify.critical_points`  :func:`critical_points` at one ``k``, :func:`empirical_k` over a
                                        list of ``k``, classified by the Hessian
:mod:`navgame.certify.certificate`      :func:`certify`: the smallest provable ``k`` of one world and the
                                        empirical check, a :class:`Certificate`
======================================  =====================================================================

Notation: ``r_d`` in the tables is the target radius ``r_T``; ``m`` is the number of interior obstacles;
``delta`` and ``eps`` are those of Assumption 2 (every pair of boundaries at least ``delta + sqrt(eps)``
apart).
"""

from navgame.certify.bounds import eps_upper_bounds, k_lower_bounds, provable_k
from navgame.certify.certificate import Certificate, certify
from navgame.certify.critical_points import (
    DEGENERATE_RTOL,
    CriticalPoint,
    EmpiricalResult,
    KCheck,
    critical_points,
    default_k_values,
    empirical_k,
    expected_index_sum,
)
from navgame.certify.newton import grad_L, hess_L

__all__ = [
    "DEGENERATE_RTOL",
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
    "grad_L",
    "hess_L",
    "k_lower_bounds",
    "provable_k",
]
