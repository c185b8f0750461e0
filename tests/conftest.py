"""Suite-wide test collection: the long tests (``@pytest.mark.slow``) run first, so that with ``pytest -n 2``
the two workers share them instead of one worker finishing them alone at the end; and each xdist worker runs
numba and torch on one thread, so that ``-n 2`` on two cores does not run four spinning threads."""

from __future__ import annotations

import os

import pytest

if os.environ.get("PYTEST_XDIST_WORKER"):  # before any test module imports numba or torch
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: the order otherwise kept
