"""``"name:key=value,..."`` strings for adversaries, controllers and target motions."""

from __future__ import annotations

import dataclasses
import inspect
from pathlib import Path
from typing import Any

__all__ = ["parse_spec", "build_from_spec", "resolve_model_path"]


def _value(text: str) -> Any:
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("inf", "+inf"):
        return float("inf")
    try:
        return int(t)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        return t


def parse_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """``"swarm:nu1=3,nu2=9"`` -> ``("swarm", {"nu1": 3, "nu2": 9})``."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"expected a non-empty spec string like 'swarm:nu1=3', got {spec!r}")
    name, _, rest = spec.strip().partition(":")
    opts: dict[str, Any] = {}
    if rest:
        for item in rest.split(","):
            key, eq, val = item.partition("=")
            if not eq or not key.strip():
                raise ValueError(f"bad option {item!r} in {spec!r}: write key=value, e.g. '{name}:gain=2'")
            opts[key.strip()] = _value(val)
    return name.strip(), opts


def _options(cls: type) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls) if f.init]
    sig = inspect.signature(cls)
    return [p for p in sig.parameters if p not in ("self",)]


def build_from_spec(spec: str, registry: dict[str, type], kind: str) -> Any:
    """Instantiate ``registry[name](**options)``; unknown names and options are errors naming the choices."""
    name, opts = parse_spec(spec)
    if name not in registry:
        raise ValueError(f"unknown {kind} {name!r}; choose one of {sorted(registry)}")
    cls = registry[name]
    allowed = _options(cls)
    unknown = set(opts) - set(allowed)
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)} for {kind} {name!r}; it takes {allowed}")
    try:
        return cls(**opts)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"bad {kind} spec {spec!r}: {exc}") from exc


def resolve_model_path(path: str | Path, fix: str) -> Path:
    """The ``.zip`` model file for ``path``: as given (``.zip`` may be left off), else relative to the
    directory holding the ``navgame``, ``training`` and ``baselines`` packages, so shipped models such as
    ``training/models/ppo_swarm4_r3.zip`` load from any working directory. FileNotFoundError with ``fix``."""
    f = Path(path)
    root = Path(__file__).resolve().parent.parent
    cands = [f, f.with_name(f.name + ".zip")]
    if not f.is_absolute():
        cands += [root / c for c in list(cands)]
    for cand in cands:
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"no PPO model at {str(path)!r}; {fix}")
