"""The benchmark's configuration: :class:`BenchConfig`, TOML parsing and validation, the packaged suites.

A sweep is a grid written as TOML. The suites shipped with navgame live once, as package data, in
``navgame/bench/suites/`` (``benchmarks/X.toml`` in a checkout links to them):

==================  =======================================================================================
suite               what it runs
==================  =======================================================================================
``quick``           ``navgame bench --quick``: every scripted adversary, 6 ratios, a few minutes on 2 cores
``default``         ``navgame bench``: the full default suite (150,000 episodes)
``baselines``       the navigation function against the robot baselines (ORCA, the shipped PPO robot ...)
==================  =======================================================================================

``--config NAME`` (a bare name: no ``/``, no ``.toml``) runs a packaged suite, ``--config FILE`` a file.

Config keys (TOML; unknown keys are an error)
---------------------------------------------

==================  =======================================================================================
key                 meaning
==================  =======================================================================================
``name``            label of the suite (default: the file's stem); default output ``runs/bench-NAME``
``description``     free text, copied to the report
``controllers``     robot controller specs, e.g. ``["navfn:k=10", "navfn:k=1000", "greedy"]``, ``"ppo:PATH"``
``adversaries``     obstacle policy specs, e.g. ``["static", "swarm:nu1=3,nu2=5", "ppo:PATH"]``
``scenarios``       scenario names (``navgame scenarios`` lists them)
``speed_ratios``    ``v_robot_max / v_obstacle_max`` values, positive
``episodes``        episodes per cell
``seed``            base seed (non-negative integer)
``chunk_size``      episodes per simulator batch and per chunk file (default 256)
``bootstrap``       bootstrap resamples for the threshold interval (default 300; 0: none)
``[overrides]``     scenario overrides (``horizon = 1200``, ``dt = 0.05``, any SimParams field, ``jitter``,
                    ``target_motion``) for every scenario; a sub-table ``[overrides.NAME]`` for one scenario
==================  =======================================================================================

A ``ppo:PATH`` spec names a checkpoint relative to the working directory or to the package root
(:func:`navgame.policies.learned.resolve_model_path`); the config's fingerprint includes the file's digest.
The output files and their columns are documented in :mod:`navgame.bench.sweep`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from navgame import __version__
from navgame.game import scenarios
from navgame.policies import make_adversary, make_controller
from navgame.policies.learned import resolve_model_path

__all__ = [
    "FORMAT_VERSION",
    "SEED_STRIDE",
    "BenchConfig",
    "parse_config",
    "load_config",
    "load_suite",
    "suite_names",
    "validate",
]

FORMAT_VERSION = 1
"""Version of the chunk-file layout; part of the fingerprint."""

SEED_STRIDE = 1_000_000
"""Episode ``e`` runs with seed ``seed * SEED_STRIDE + e``; hence at most this many episodes per cell."""

SUITES = resources.files("navgame.bench") / "suites"
"""The packaged suites (``NAME.toml``)."""

_KEYS = {
    "name": str,
    "description": str,
    "controllers": list,
    "adversaries": list,
    "scenarios": list,
    "speed_ratios": list,
    "episodes": int,
    "seed": int,
    "chunk_size": int,
    "bootstrap": int,
    "overrides": dict,
}
_REQUIRED = ["controllers", "adversaries", "scenarios", "speed_ratios", "episodes"]
_GRID_AXES = {"speed_ratio", "adversary", "controller", "k"}


@dataclass(frozen=True)
class BenchConfig:
    """A validated sweep grid (see the module docstring for the keys)."""

    name: str
    controllers: tuple[str, ...]
    adversaries: tuple[str, ...]
    scenarios: tuple[str, ...]
    speed_ratios: tuple[float, ...]
    episodes: int
    seed: int = 0
    chunk_size: int = 256
    bootstrap: int = 300
    description: str = ""
    overrides: dict[str, Any] = field(default_factory=dict)
    scenario_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The config as TOML-shaped plain data (``overrides`` with per-scenario sub-tables)."""
        d = asdict(self)
        ov = dict(d.pop("overrides"))
        ov.update({k: dict(v) for k, v in d.pop("scenario_overrides").items()})
        d.update(
            controllers=list(self.controllers),
            adversaries=list(self.adversaries),
            scenarios=list(self.scenarios),
            speed_ratios=list(self.speed_ratios),
            overrides=ov,
        )
        return d

    def fingerprint(self) -> str:
        """Hash of everything that determines the episodes and their chunking (not ``description``)."""
        d = self.to_dict()
        d.pop("description")
        d.pop("name")
        d.pop("bootstrap")  # tables only; they are recomputed on every run
        # a learned policy is named by its path; its checkpoint's content decides the episodes
        models = {
            spec: _file_digest(spec[4:])
            for spec in self.controllers + self.adversaries
            if spec.startswith("ppo:")
        }
        key: dict[str, Any] = {"format": FORMAT_VERSION, "navgame": __version__, "config": d}
        if models:
            key["models"] = models
        blob = json.dumps(key, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def scenario_kwargs(self, scenario: str) -> dict[str, Any]:
        """Overrides passed to :func:`navgame.game.scenarios.make` for ``scenario`` (common, then specific)."""
        out = dict(self.overrides)
        out.update(self.scenario_overrides.get(scenario, {}))
        return out

    def cells(self) -> Iterator[tuple[int, int, int, int]]:
        """Cell indices ``(controller, adversary, scenario, ratio)`` in canonical order."""
        for ci in range(len(self.controllers)):
            for ai in range(len(self.adversaries)):
                for si in range(len(self.scenarios)):
                    for ri in range(len(self.speed_ratios)):
                        yield ci, ai, si, ri

    @property
    def n_chunks(self) -> int:
        """Chunks per cell."""
        return -(-self.episodes // self.chunk_size)

    @property
    def total_episodes(self) -> int:
        """Episodes in the whole sweep."""
        return (
            len(self.controllers)
            * len(self.adversaries)
            * len(self.scenarios)
            * len(self.speed_ratios)
            * self.episodes
        )


def _file_digest(path: str) -> str | None:
    """SHA-256 of the model file ``path`` resolves to (:func:`resolve_model_path`), None if none."""
    try:
        return hashlib.sha256(resolve_model_path(path, "").read_bytes()).hexdigest()
    except FileNotFoundError:
        return None


def _fail(msg: str) -> ValueError:
    return ValueError(f"bad bench config: {msg}")


def parse_config(raw: dict[str, Any], name: str = "custom") -> BenchConfig:
    """Check the shape of a config mapping (keys, types, ranges) and build a :class:`BenchConfig`.

    Does not construct controllers, adversaries or scenarios; :func:`validate` does.
    """
    if not isinstance(raw, dict):
        raise _fail("expected a table of keys")
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise _fail(f"unknown key(s) {unknown}; known keys: {sorted(_KEYS)}")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise _fail(f"missing key(s) {missing}")
    for key, typ in _KEYS.items():
        if key in raw:
            val = raw[key]
            ok = isinstance(val, typ) and not (typ is int and isinstance(val, bool))
            if not ok:
                raise _fail(f"{key!r} must be a {typ.__name__}, got {type(val).__name__} {val!r}")
    lists: dict[str, tuple[str, ...]] = {}
    for key in ("controllers", "adversaries", "scenarios"):
        vals = raw[key]
        if not vals:
            raise _fail(f"{key!r} is empty: the grid needs at least one entry")
        if not all(isinstance(v, str) and v.strip() for v in vals):
            raise _fail(f"{key!r} must be a list of non-empty strings, got {vals!r}")
        vals = [v.strip() for v in vals]
        if len(set(vals)) != len(vals):
            raise _fail(f"{key!r} has duplicate entries: {vals!r}")
        lists[key] = tuple(vals)
    ratios_raw = raw["speed_ratios"]
    if not ratios_raw:
        raise _fail("'speed_ratios' is empty: the grid needs at least one ratio")
    ratios: list[float] = []
    for r in ratios_raw:
        if isinstance(r, bool) or not isinstance(r, (int, float)):
            raise _fail(f"speed ratios must be numbers, got {r!r}")
        if not (r > 0 and math.isfinite(r)):
            raise _fail(f"speed ratios must be positive and finite, got {r!r}")
        ratios.append(float(r))
    if len(set(ratios)) != len(ratios):
        raise _fail(f"'speed_ratios' has duplicate entries: {ratios}")
    episodes = raw["episodes"]
    if not 1 <= episodes <= SEED_STRIDE:
        raise _fail(f"'episodes' must be between 1 and {SEED_STRIDE}, got {episodes}")
    seed = raw.get("seed", 0)
    if seed < 0 or seed > (2**62) // SEED_STRIDE:
        raise _fail(f"'seed' must be a non-negative integer below {(2**62) // SEED_STRIDE}, got {seed}")
    chunk = raw.get("chunk_size", 256)
    if chunk < 1:
        raise _fail(f"'chunk_size' must be >= 1, got {chunk}")
    boot = raw.get("bootstrap", 300)
    if boot < 0:
        raise _fail(f"'bootstrap' must be >= 0, got {boot}")
    common: dict[str, Any] = {}
    specific: dict[str, dict[str, Any]] = {}
    for key, val in raw.get("overrides", {}).items():
        if isinstance(val, dict):
            if key not in lists["scenarios"]:
                raise _fail(
                    f"[overrides.{key}] names a scenario that is not in 'scenarios' {lists['scenarios']}"
                )
            for k2 in val:
                if isinstance(val[k2], dict):
                    raise _fail(f"[overrides.{key}.{k2}]: overrides nest one level only")
            specific[key] = dict(val)
        else:
            common[key] = val
    for where, ov in [("overrides", common)] + [(f"overrides.{k}", v) for k, v in specific.items()]:
        bad = sorted(set(ov) & _GRID_AXES)
        if bad:
            raise _fail(
                f"[{where}] sets {bad}: speed ratio, adversary and controller are grid axes; set them with "
                "'speed_ratios', 'adversaries' and 'controllers' (k with e.g. 'navfn:k=50')"
            )
    return BenchConfig(
        name=str(raw.get("name", name)),
        description=str(raw.get("description", "")),
        controllers=lists["controllers"],
        adversaries=lists["adversaries"],
        scenarios=lists["scenarios"],
        speed_ratios=tuple(ratios),
        episodes=int(episodes),
        seed=int(seed),
        chunk_size=int(chunk),
        bootstrap=int(boot),
        overrides=common,
        scenario_overrides={k: specific[k] for k in lists["scenarios"] if k in specific},
    )


def _parse_toml(text: str, where: str, name: str) -> BenchConfig:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"bench config {where!r} is not valid TOML: {exc}") from exc
    return parse_config(raw, name=name)


def suite_names() -> list[str]:
    """Names of the packaged suites (``navgame/bench/suites/NAME.toml``), sorted."""
    return sorted(p.name[: -len(".toml")] for p in SUITES.iterdir() if p.name.endswith(".toml"))


def load_suite(name: str) -> BenchConfig:
    """The packaged suite ``name`` (``"quick"``, ``"default"``, ``"baselines"``: :func:`suite_names`)."""
    res = SUITES / f"{name}.toml"
    if not res.is_file():
        raise FileNotFoundError(
            f"no packaged bench suite {name!r}; choose one of {suite_names()}, or pass a "
            "TOML file (see benchmarks/default.toml)"
        )
    return _parse_toml(res.read_text(), f"{name} (packaged suite)", name)


def load_config(path: str | os.PathLike[str]) -> BenchConfig:
    """Read and shape-check a TOML config file; a bare name (no ``/``, no ``.toml``) is a packaged suite."""
    text = os.fspath(path)
    if isinstance(path, str) and "/" not in text and os.sep not in text and not text.endswith(".toml"):
        return load_suite(text)
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"bench config {str(p)!r} not found; see benchmarks/default.toml for an example, "
            f"or name a packaged suite ({', '.join(suite_names())})"
        )
    return _parse_toml(p.read_text(), str(p), p.stem)


def validate(cfg: BenchConfig) -> None:
    """Construct every controller, adversary and scenario (at every ratio) once; errors name the entry.

    Raises :class:`ValueError` before any episode runs.
    """
    for spec in cfg.controllers:
        try:
            make_controller(spec)
        except Exception as exc:  # noqa: BLE001 - re-raised with the entry named
            raise _fail(f"controller {spec!r}: {exc}") from exc
    for spec in cfg.adversaries:
        try:
            make_adversary(spec)
        except Exception as exc:  # noqa: BLE001
            raise _fail(f"adversary {spec!r}: {exc}") from exc
    for name in cfg.scenarios:
        kw = cfg.scenario_kwargs(name)
        for r in cfg.speed_ratios:
            try:
                sc = scenarios.make(name, speed_ratio=r, **kw)
            except Exception as exc:  # noqa: BLE001
                raise _fail(f"scenario {name!r} with overrides {kw} at speed ratio {r:g}: {exc}") from exc
        try:
            sc.sample_start([cfg.seed * SEED_STRIDE])
        except Exception as exc:  # noqa: BLE001
            raise _fail(f"scenario {name!r}: cannot sample a start: {exc}") from exc
