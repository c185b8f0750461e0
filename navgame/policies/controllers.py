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
from navgame.sim import BatchSim, RobotLaw

__all__ = [
    "Controller",
    "NavFnController",
    "PotentialFieldController",
    "GreedyController",
    "ExternalController",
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

    def reset(self, sim: BatchSim) -> None:  # noqa: B027 - optional hook
        """Called by :meth:`BatchSim.reset`."""

    def velocity(self, sim: BatchSim) -> NDArray[np.float64]:
        """External controllers: the robot velocity (B, n) for this step."""
        raise NotImplementedError

    def spec(self) -> str:
        """The string that rebuilds this controller with :func:`make_controller`."""
        return self.name


@dataclass
class NavFnController(Controller):
    """The navigation-function law (eq. 3) with speed cap. ``k``: the tuning parameter; ``gain``: ``c``."""

    k: float = 10.0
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

    def reset(self, sim: BatchSim) -> None:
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


registry.register("controller", "navfn", NavFnController, source="navgame")
registry.register("controller", "potential_field", PotentialFieldController, source="navgame")
registry.register("controller", "greedy", GreedyController, source="navgame")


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
