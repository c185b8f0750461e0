"""navgame: red-teaming provably safe reactive navigation.

The robot runs the time-varying navigation function of "Navigation Functions with Moving Destinations and
Obstacles" (``phi = J / (J^k + beta)^(1/k)``, ``u = -c grad phi``); the obstacles are the adversaries.
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache by the source of every module with kernels.

    numba invalidates a cached kernel only when *its own* file changes, but the simulator's kernel inlines
    the navigation function from navfn.py: after an edit to navfn.py alone it would keep running the old code.
    A cache directory per source digest rules that out. ``NUMBA_CACHE_DIR`` set by the user wins.
    """
    if "NUMBA_CACHE_DIR" in _os.environ:
        return
    here = _Path(__file__).resolve().parent
    h = _hashlib.sha256()
    for path in sorted(here.rglob("*.py")):
        text = path.read_bytes()
        if b"numba" in text:  # every module that compiles or calls a kernel
            h.update(path.relative_to(here).as_posix().encode() + b"\0" + text)
    base = _Path(_os.environ.get("XDG_CACHE_HOME", _Path.home() / ".cache")) / "navgame" / "numba"
    _os.environ["NUMBA_CACHE_DIR"] = str(base / h.hexdigest()[:16])


_numba_cache_dir()

from navgame.core.world import InvalidWorldError, SphereWorld  # noqa: E402

__version__ = "0.1.0"
__all__ = ["InvalidWorldError", "SphereWorld", "__version__"]
