"""Names that moved to another module keep importing from their old one, with a DeprecationWarning naming the
new home: ``__getattr__ = moved(__name__, {"OldName": "new.module"})`` at the end of the old module."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["moved"]


def moved(module: str, table: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that serves each name of ``table`` (name -> the module it moved to) from its new
    module, warning once per use; any other name is the usual AttributeError."""

    def __getattr__(name: str) -> Any:
        if name not in table:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(
            f"{module}.{name} moved to {table[name]}.{name}; import it from there",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(table[name]), name)

    return __getattr__
