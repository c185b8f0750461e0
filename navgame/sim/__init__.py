"""The batched simulator: parameters and named contracts (:mod:`~navgame.sim.params`), the numba kernel
(:mod:`~navgame.sim.kernel`), the batch and its state (:mod:`~navgame.sim.batch`) and observations
(:mod:`~navgame.sim.observations`). The public names of ``batch`` and ``params`` are re-exported here."""

from navgame.sim import batch, params
from navgame.sim.batch import *  # noqa: F403 - the package's API is its modules' __all__
from navgame.sim.params import *  # noqa: F403

__all__ = [*batch.__all__, *params.__all__]
