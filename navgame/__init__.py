"""navgame: red-teaming provably safe reactive navigation.

The robot runs the time-varying navigation function of "Navigation Functions with Moving Destinations and
Obstacles" (``phi = J / (J^k + beta)^(1/k)``, ``u = -c grad phi``); the obstacles are the adversaries.
``docs/ARCHITECTURE.md`` maps the layers.
"""

import os as _os

from navgame import provenance as _provenance

if "NUMBA_CACHE_DIR" not in _os.environ:  # before numba is imported; a user's setting wins
    _os.environ["NUMBA_CACHE_DIR"] = _provenance.numba_cache_dir()

from navgame.core.world import InvalidWorldError, SphereWorld  # noqa: E402

__version__ = "0.2.0"
__all__ = ["InvalidWorldError", "SphereWorld", "__version__"]
