"""The one-time notice that numba is compiling the simulator's kernels (a cold cache: about a minute).

numba compiles the kernels on their first call and caches them on disk (navgame's
:func:`~navgame.provenance.numba_cache_dir`, or the user's ``NUMBA_CACHE_DIR``); without a cached kernel index
(``*.nbi``) the first step of a :class:`~navgame.sim.BatchSim` takes about a minute. :func:`compile_notice`
says so once per process: the ``navgame`` command prints it before a simulating command, and the library
(:meth:`navgame.sim.BatchSim.step`) logs it on the ``navgame`` logger at ``WARNING`` (shown on stderr unless
logging is configured otherwise; silence it with ``logging.getLogger("navgame").setLevel(logging.ERROR)``).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import TextIO

from navgame import provenance

__all__ = ["NUMBA_NOTICE", "LOGGER", "kernels_cached", "compile_notice"]

NUMBA_NOTICE = "compiling numba kernels (first run after an install or an edit, about a minute)..."
"""What :func:`compile_notice` says."""

LOGGER = logging.getLogger("navgame")
"""The library's logger (the notice's channel outside the ``navgame`` command)."""

_CHECKED: list[bool] = [False]  # once per process


def kernels_cached() -> bool:
    """Whether numba's cache directory holds the simulator's step kernel already (its index,
    ``kernel.step*.nbi``: the long compile; other kernels, e.g. ``navgame certify``'s, compile in seconds)."""
    cache = Path(os.environ.get("NUMBA_CACHE_DIR") or provenance.numba_cache_dir())
    return cache.is_dir() and next(cache.rglob("kernel.step*.nbi"), None) is not None


def compile_notice(file: TextIO | None = None, *, once: bool = True) -> bool:
    """Say :data:`NUMBA_NOTICE` when the cache is cold (:func:`kernels_cached`); returns whether it did.

    ``file``: print it there (the command's stderr); ``None``: log it on :data:`LOGGER` at ``WARNING``.
    With ``once`` (each new :class:`~navgame.sim.BatchSim`), only the first call of the process looks at the
    cache; the command passes ``once=False`` (it asks once) and still marks the process as checked, so that
    its simulators stay quiet."""
    if once and _CHECKED[0]:
        return False
    _CHECKED[0] = True
    if kernels_cached():
        return False
    if file is None:
        LOGGER.warning(NUMBA_NOTICE)
    else:
        print(NUMBA_NOTICE, file=file, flush=True)
    return True
