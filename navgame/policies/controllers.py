"""Robot controllers. Built-in analytic laws run inside the simulator's kernel at every substep; external
controllers (learned policies, ORCA) give one velocity per step that the kernel holds over the step.

===================  ======================================================================================
name                 law
===================  ======================================================================================
``navfn``            the paper's ``u = -c grad phi`` (eq. 3) with speed cap: ``|u| = min(v_max, c |grad phi|)``
                     along ``-grad phi / |grad phi|``; ``gain=inf`` (default) is the saturated limit
                     ``u = -v_max grad phi / |grad phi|``, the only practical choice at large k where
                     ``|grad phi|`` is ``1e-1000`` on the plateaus
``potential_field``  Khatib's attractive/repulsive superposition (local minima by design)
``greedy``           straight at the target center at full speed
``nfsafe``           a safety filter over any per-step controller (``nfsafe:ppo:PATH``, ``nfsafe:orca``): its
                     velocity outside a clearance layer, the navigation-function law inside
                     (:class:`SafetyFilter`)
===================  ======================================================================================

Kinematics (single integrator or unicycle via feedback linearization) are a simulator setting and apply to
every controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.sim import DEFAULT_K, BatchSim, RobotLaw, reset_hook

__all__ = [
    "Controller",
    "NavFnController",
    "PotentialFieldController",
    "GreedyController",
    "ExternalController",
    "SafetyFilter",
    "make_controller",
]


class Controller:
    """Base class (the simulator's :class:`~navgame.sim.KernelController`). ``law`` selects the kernel's
    feedback law; :class:`~navgame.sim.RobotLaw` ``EXTERNAL`` controllers implement :meth:`velocity`."""

    law: RobotLaw = RobotLaw.EXTERNAL
    name: str = "controller"

    def params_array(self) -> NDArray[np.float64]:
        """Parameters handed to the kernel."""
        return np.zeros(3)

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:  # noqa: B027 - optional hook
        """Called by :meth:`BatchSim.reset` (``mask`` None: every world) and :meth:`BatchSim.reset_worlds`
        (``mask``: the restarted worlds, whose per-world state alone it resets)."""

    def velocity(self, sim: BatchSim) -> NDArray[np.float64]:
        """External controllers: the robot velocity (B, n) for this step."""
        raise NotImplementedError

    def spec(self) -> str:
        """The string that rebuilds this controller with :func:`make_controller`."""
        return self.name


@dataclass
class NavFnController(Controller):
    """The navigation-function law (eq. 3) with speed cap. ``k``: the tuning parameter; ``gain``: ``c``."""

    k: float = DEFAULT_K
    gain: float = math.inf
    law = RobotLaw.NAVFN
    name = "navfn"

    def __post_init__(self) -> None:
        if not (self.k >= 1 and math.isfinite(self.k)):
            raise ValueError(f"navfn k must be a finite number >= 1, got {self.k}")
        if not self.gain > 0:
            raise ValueError(f"navfn gain c must be > 0 (inf for the saturated law), got {self.gain}")

    def params_array(self) -> NDArray[np.float64]:
        return np.array([self.k, math.log(self.gain) if math.isfinite(self.gain) else math.inf, 0.0])

    def spec(self) -> str:
        return f"navfn:k={self.k:g},gain={self.gain:g}"


@dataclass
class PotentialFieldController(Controller):
    """Khatib: ``u = -k_att (x - x_T) + sum k_rep (1/d - 1/d0) / d^2 n`` over surfaces within ``d0``
    (``d0`` in units of rho0 when ``relative=True``), capped at ``v_max``."""

    k_att: float = 1.0
    k_rep: float = 0.01
    d0: float = 0.15
    law = RobotLaw.POTENTIAL_FIELD
    name = "potential_field"

    def __post_init__(self) -> None:
        if not (self.k_att > 0 and self.k_rep >= 0 and self.d0 > 0):
            raise ValueError("potential_field needs k_att > 0, k_rep >= 0, d0 > 0")
        self._scale = 1.0

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        self._scale = sim.params.rho0

    def params_array(self) -> NDArray[np.float64]:
        s = self._scale
        return np.array([self.k_att, self.k_rep * s**3, self.d0 * s])

    def spec(self) -> str:
        return f"potential_field:k_att={self.k_att:g},k_rep={self.k_rep:g},d0={self.d0:g}"


@dataclass
class GreedyController(Controller):
    """Straight at the target center at full speed: the lower bound any method should beat."""

    law = RobotLaw.GREEDY
    name = "greedy"


class ExternalController(Controller):
    """Wraps a function ``sim -> (B, n)`` velocities (e.g. a learned policy)."""

    law = RobotLaw.EXTERNAL

    def __init__(self, fn: Any, name: str = "external") -> None:
        self.fn = fn
        self.name = name

    def velocity(self, sim: BatchSim) -> NDArray[np.float64]:
        return np.asarray(self.fn(sim), dtype=np.float64)


class SafetyFilter(Controller):
    """A navigation-function safety filter (a shield) over any controller that gives a velocity per step.

    The rule, applied by the kernel at every substep with the clearance ``c`` of the robot (distance to the
    nearest obstacle surface or to the workspace boundary) in units of ``rho0``:

    ==========================  ==================================================================
    clearance                   velocity
    ==========================  ==================================================================
    ``c >= layer``              the inner controller's velocity ``u_in`` (held over the step)
    ``layer / 2 < c < layer``   ``w u_nf + (1 - w) u_in`` with ``w = 2 (1 - c / layer)`` (0 to 1)
    ``c <= layer / 2``          ``u_nf``, the navigation-function law (:class:`NavFnController` with
                                tuning ``k``, saturated at the robot's speed cap)
    ==========================  ==================================================================

    The claim: the filtered robot collides only where the navigation-function robot would, from a state
    with clearance ``<= layer / 2``. The learned velocity cannot cross the layer: the kernel's substeps are
    bounded by a fraction of the free path (no substep jumps a surface), and the law is re-evaluated as
    the clearance shrinks, so the robot enters the inner half of the layer under its own substeps and
    from there moves by ``-grad phi``, which on the obstacles' boundaries points into the free space
    (phi = 1 there and < 1 inside: the navigation function's collision avoidance). The rule is tested
    against the red team with an inner controller that steers straight into the nearest obstacle
    (``tests/test_safety_filter.py``): it collides in every episode unfiltered and in none filtered at speed
    ratios >= 1.

    Parameters
    ----------
    inner:
        The controller to filter: a spec (``"ppo:PATH"``, ``"orca"``) or a :class:`Controller` whose law is
        ``EXTERNAL`` (kernel laws such as ``navfn`` need no filter).
    layer:
        The layer's thickness in units of ``rho0`` (default 0.1: two steps of the fastest closing speed at
        ratio 1, ``2 * 2 * 0.3 * 0.05 / rho0`` on the 0.6-rho0-per-second scenarios).
    k:
        The navigation function's tuning parameter inside the layer (default 10; collision avoidance holds
        for every ``k >= 1``, the benchmark found no navfn collision at k = 2 and 10).
    """

    law = RobotLaw.FILTERED
    name = "nfsafe"

    def __init__(self, inner: str | Controller = "", layer: float = 0.1, k: float = DEFAULT_K) -> None:
        if isinstance(inner, str) and not inner.strip():
            raise ValueError("nfsafe needs the controller to filter: 'nfsafe:ppo:PATH' or 'nfsafe:orca'")
        self.inner = make_controller(inner)
        if not RobotLaw(self.inner.law) == RobotLaw.EXTERNAL:
            raise ValueError(
                f"nfsafe filters controllers that give a velocity per step (ppo, orca, ...); "
                f"{self.inner.spec()!r} runs in the kernel already and needs no filter"
            )
        if not (0.0 < float(layer) < 1.0):
            raise ValueError(f"nfsafe layer must be in (0, 1) (units of rho0), got {layer}")
        if not (float(k) >= 1 and math.isfinite(float(k))):
            raise ValueError(f"nfsafe k must be a finite number >= 1, got {k}")
        self.layer = float(layer)
        self.k = float(k)

    def params_array(self) -> NDArray[np.float64]:
        return np.array([self.k, math.inf, self.layer])

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        reset_hook(self.inner, sim, mask)

    def velocity(self, sim: BatchSim) -> NDArray[np.float64]:
        return self.inner.velocity(sim)

    def spec(self) -> str:
        return f"nfsafe:{self.inner.spec()},layer={self.layer:g},k={self.k:g}"


registry.register("controller", "navfn", NavFnController, source="navgame")
registry.register("controller", "potential_field", PotentialFieldController, source="navgame")
registry.register("controller", "greedy", GreedyController, source="navgame")
registry.register("controller", "nfsafe", SafetyFilter, source="navgame")


def make_controller(spec: str | Controller) -> Controller:
    """Build a controller from a spec: ``"navfn:k=50"``, ``"greedy"``, a plug-in such as ``"orca"`` or
    ``"ppo:PATH"`` (from ``baselines``), or ``"package.module:Class[:key=value,...]"``."""
    if isinstance(spec, Controller):
        return spec
    ctrl = registry.build("controller", spec)
    if not hasattr(ctrl, "law") or not hasattr(ctrl, "params_array"):
        raise registry.RegistryError(
            f"controller spec {spec!r} built a {type(ctrl).__name__}, which is not a navgame Controller; "
            "subclass navgame.policies.controllers.Controller"
        )
    return ctrl
