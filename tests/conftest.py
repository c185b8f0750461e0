"""Suite-wide test collection: the long tests (``@pytest.mark.slow``) run first, so that with ``pytest -n 2``
the two workers share them instead of one worker finishing them alone at the end."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: the order otherwise kept
