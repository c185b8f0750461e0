"""The batched simulator: parameters and named contracts (:mod:`~navgame.sim.params`), the numba kernel
(:mod:`~navgame.sim.kernel`), the batch and its state (:mod:`~navgame.sim.batch`) and observations
(:mod:`~navgame.sim.observations`)."""

from navgame.sim.batch import BatchSim, KernelController, KernelTargetMotion, SimState
from navgame.sim.params import (
    CAPTURE,
    COLLISION,
    OUTCOME_NAMES,
    RUNNING,
    TIMEOUT,
    Kinematics,
    Outcome,
    RobotLaw,
    SimParams,
    TargetLaw,
)

__all__ = [
    "BatchSim",
    "KernelController",
    "KernelTargetMotion",
    "SimState",
    "SimParams",
    "Outcome",
    "RUNNING",
    "CAPTURE",
    "COLLISION",
    "TIMEOUT",
    "OUTCOME_NAMES",
    "Kinematics",
    "RobotLaw",
    "TargetLaw",
]
