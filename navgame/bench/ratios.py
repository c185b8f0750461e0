"""A suite's speed ratios: the grid's ``speed_ratios`` list and critical mode's ``[critical]`` table (the
bisection range ``ratio_range``, its tolerance and probe grid), each checked with a one-line error."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

from navgame.bench.critical import log_grid

__all__ = ["CRITICAL_DEFAULTS", "CriticalSettings", "fail", "parse_critical", "parse_speed_ratios"]

CRITICAL_DEFAULTS: dict[str, Any] = {"ratio_range": [0.25, 8.0], "rtol": 0.01, "probes": 8}
"""The ``[critical]`` table's keys and defaults."""


def fail(msg: str) -> ValueError:
    """The error of a bad bench config: ``bad bench config: MSG``."""
    return ValueError(f"bad bench config: {msg}")


@dataclass(frozen=True)
class CriticalSettings:
    """The ``[critical]`` table: bisection range ``ratio_range = [ratio_min, ratio_max]``, ``rtol`` and
    ``probes``."""

    ratio_min: float = 0.25
    ratio_max: float = 8.0
    rtol: float = 0.01
    probes: int = 8

    @property
    def ratio_range(self) -> tuple[float, float]:
        """The bisection range ``(ratio_min, ratio_max)``."""
        return (self.ratio_min, self.ratio_max)

    @property
    def grid(self) -> tuple[float, ...]:
        """The probe ratios (:func:`navgame.bench.critical.log_grid`): the grid tables' speed ratios."""
        return tuple(float(r) for r in log_grid(self.ratio_min, self.ratio_max, self.probes))


def parse_critical(raw: Any) -> CriticalSettings:
    """The ``[critical]`` table, checked (defaults: :data:`CRITICAL_DEFAULTS`)."""
    if not isinstance(raw, dict):
        raise fail("[critical] must be a table")
    raw = dict(raw)
    former = [k for k in ("ratio_min", "ratio_max") if k in raw]
    if former:  # the range's keys before 2026-12-24
        if "ratio_range" in raw:
            raise fail(
                "[critical] ratio_min / ratio_max are the former form of ratio_range; keep ratio_range"
            )
        warnings.warn(
            "[critical] ratio_min / ratio_max are now one key, ratio_range = [min, max]; rename them",
            FutureWarning,
            stacklevel=4,
        )
        lo, hi = CRITICAL_DEFAULTS["ratio_range"]
        raw["ratio_range"] = [raw.pop("ratio_min", lo), raw.pop("ratio_max", hi)]
    unknown = sorted(set(raw) - set(CRITICAL_DEFAULTS))
    if unknown:
        raise fail(f"unknown key(s) {unknown} in [critical]; known keys: {sorted(CRITICAL_DEFAULTS)}")
    vals = {**CRITICAL_DEFAULTS, **raw}
    rng = vals.pop("ratio_range")
    if not isinstance(rng, list) or len(rng) != 2:
        raise fail(f"[critical] ratio_range must be two numbers [min, max], got {rng!r}")
    vals["ratio_min"], vals["ratio_max"] = rng
    for key, val in vals.items():
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            name = f"ratio_range {rng!r}" if key.startswith("ratio_") else f"{key} {val!r}"
            raise fail(f"[critical] {name}: must be finite numbers")
    if not 0 < vals["ratio_min"] < vals["ratio_max"]:
        raise fail(f"[critical] ratio_range needs 0 < min < max, got {rng!r}")
    if not vals["rtol"] > 0:
        raise fail(f"[critical] rtol must be positive, got {vals['rtol']}")
    if not isinstance(vals["probes"], int) or vals["probes"] < 2:
        raise fail(f"[critical] probes must be an integer >= 2, got {vals['probes']!r}")
    return CriticalSettings(
        float(vals["ratio_min"]), float(vals["ratio_max"]), float(vals["rtol"]), int(vals["probes"])
    )


def parse_speed_ratios(raw: Any) -> list[float]:
    """``speed_ratios``: a non-empty list of distinct positive finite numbers."""
    if not raw:
        raise fail("'speed_ratios' is empty: the grid needs at least one ratio")
    ratios: list[float] = []
    for r in raw:
        if isinstance(r, bool) or not isinstance(r, (int, float)):
            raise fail(f"speed ratios must be numbers, got {r!r}")
        if not (r > 0 and math.isfinite(r)):
            raise fail(f"speed ratios must be positive and finite, got {r!r}")
        ratios.append(float(r))
    if len(set(ratios)) != len(ratios):
        raise fail(f"'speed_ratios' has duplicate entries: {ratios}")
    return ratios
