"""Names that changed keep working for now, with a warning naming the new one: a name that moved to another
module imports from its old one (``__getattr__ = moved(__name__, {"OldName": "new.module"})`` at the end of the
old module; a DeprecationWarning), and a renamed keyword argument or config key reads under its former name
(:func:`renamed`; a FutureWarning, shown to users of the command line too)."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["moved", "renamed", "RENAMED"]

RENAMED: dict[str, str] = {"ratios": "speed_ratios", "eval_ratios": "eval_speed_ratios"}
"""Former names of keyword arguments, config keys and flags -> their names now (one name per concept: a
ratio ``speed_ratio``, a list of them ``speed_ratios``, a range ``ratio_range``)."""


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


def renamed(where: str, old: str, old_value: Any, new_value: Any) -> Any:
    """The value of the argument whose former name was ``old`` (``RENAMED[old]`` now): ``new_value``, or
    ``old_value`` with a FutureWarning when only the former name was given (``None``: not given); both is a
    TypeError naming the one to keep."""
    new = RENAMED[old]
    if old_value is None:
        return new_value
    if new_value is not None:
        raise TypeError(f"{where}: {old} is the former name of {new}; give {new} only")
    warnings.warn(f"{where}: {old} is now called {new}; rename it", FutureWarning, stacklevel=3)
    return old_value
