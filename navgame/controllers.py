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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from navgame.sim import BatchSim

__all__ = [
    "Controller",
    "NavFnController",
    "PotentialFieldController",
    "GreedyController",
    "ExternalController",
    "CONTROLLERS",
    "make_controller",
]


class Controller:
    """Base class. ``mode`` selects the kernel's law (0 navfn, 1 potential field, 2 greedy, 3 external)."""

    mode: int = 3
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
    mode = 0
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
    mode = 1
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

    mode = 2
    name = "greedy"


class ExternalController(Controller):
    """Wraps a function ``sim -> (B, n)`` velocities (e.g. a learned policy)."""

    mode = 3

    def __init__(self, fn: Any, name: str = "external") -> None:
        self.fn = fn
        self.name = name

    def velocity(self, sim: BatchSim) -> NDArray[np.float64]:
        return np.asarray(self.fn(sim), dtype=np.float64)


CONTROLLERS: dict[str, type[Controller]] = {
    "navfn": NavFnController,
    "potential_field": PotentialFieldController,
    "greedy": GreedyController,
}


def make_controller(spec: str | Controller) -> Controller:
    """Build a controller from ``"name:key=value,..."`` (e.g. ``"navfn:k=50"``), or ``"ppo:PATH"`` for a
    PPO robot, ``"orca"`` for ORCA (``baselines``)."""
    from navgame.spec import build_from_spec

    if isinstance(spec, Controller):
        return spec
    name, _, rest = spec.partition(":")
    if name == "ppo":
        from baselines.ppo_robot import PPORobotController

        if not rest:
            raise ValueError("ppo controller needs a model path: 'ppo:PATH/TO/model.zip'")
        return PPORobotController(rest)
    if name == "orca":
        from baselines.orca import ORCAController

        return build_from_spec(spec, {"orca": ORCAController}, "controller")  # type: ignore[return-value]
    return build_from_spec(spec, CONTROLLERS, "controller")  # type: ignore[return-value]
