"""navgame: red-teaming provably safe reactive navigation.

The robot runs the time-varying navigation function of "Navigation Functions with Moving Destinations and
Obstacles" (``phi = J / (J^k + beta)^(1/k)``, ``u = -c grad phi``); the obstacles are the adversaries.
"""

from navgame.world import InvalidWorldError, SphereWorld

__version__ = "0.1.0"
__all__ = ["InvalidWorldError", "SphereWorld", "__version__"]
