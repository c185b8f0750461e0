"""The benchmark's configuration: :class:`BenchConfig`, TOML parsing and validation, the packaged suites.

A sweep is a grid written as TOML. The suites shipped with navgame live once, as package data, in
``navgame/bench/suites/`` (``benchmarks/X.toml`` in a checkout links to them); ``--config NAME`` (a bare name:
no ``/``, no ``.toml``) runs one, ``--config FILE`` a file:

==================  =======================================================================================
suite               what it runs
==================  =======================================================================================
``quick``           ``navgame bench --quick``: grid mode, every scripted adversary, 11 log-spaced ratios
                    0.25-8, 80 starts per cell; under 3 minutes on 2 cores
``default``         ``navgame bench``: critical mode, 5 controllers x 5 adversaries x 3 scenarios, 256
                    starts per cell, bisection on 0.25-8; under 20 minutes on 2 cores
``k_sweep``         the robust threshold against navfn's k (1 ... 1000 and each scenario's certified k, a
                    ``[placeholders]`` value), swarm4 and fig4: draws ``threshold_vs_k.png``
``baselines``       the navigation function against the robot baselines (ORCA, the shipped PPO robot ...)
==================  =======================================================================================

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
``mode``            ``"grid"`` (default: every start at every ratio of ``speed_ratios``) or ``"critical"``
                    (every start's critical ratio by bisection, :mod:`navgame.bench.critical_sweep`)
``[critical]``      critical mode only: ``ratio_range`` (default ``[0.25, 8]``; formerly ``ratio_min`` and
                    ``ratio_max``), ``rtol`` (0.01), ``probes`` (8): the bisection range, its relative
                    tolerance and the log-spaced probe grid
                    every start runs on first (its episodes are the grid tables' speed ratios; no
                    ``speed_ratios`` key in this mode); ``chunk_size`` then counts *starts* per chunk
``[overrides]``     scenario overrides (``horizon = 1200``, ``dt = 0.05``, any SimParams field, ``jitter``,
                    ``target_motion``) for every scenario; a sub-table ``[overrides.NAME]`` for one scenario
``[placeholders]``  per-scenario values substituted into specs: ``[placeholders.swarm4] certified_k = 51980``
                    makes the controller ``"navfn:k={certified_k}"`` run as ``navfn:k=51980`` on swarm4 (and
                    be written so in every table); every placeholder a spec uses must be set for every scenario
==================  =======================================================================================

Adding an adversary (or controller) to a suite is one line: append its spec to ``adversaries``. A spec is a
registered name with options (``navgame list``), or ``module:Class`` from a file beside the config, in the
current directory or on the path (docs/ARCHITECTURE.md). A ``ppo:PATH`` spec names a checkpoint relative to the
working directory or to the package root (:func:`navgame.policies.learned.resolve_model_path`); the config's
fingerprint includes the file's digest. The output files and their columns: :mod:`navgame.bench.sweep`.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tomllib
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from navgame import __version__, registry
from navgame.bench.ratios import CriticalSettings, fail, parse_critical, parse_speed_ratios
from navgame.game import scenarios
from navgame.game.rollout import rollout
from navgame.policies import make_adversary, make_controller
from navgame.policies.learned import resolve_model_path

__all__ = [
    "model_digest",
    "FORMAT_VERSION",
    "MODES",
    "SEED_STRIDE",
    "BenchConfig",
    "parse_config",
    "load_config",
    "load_suite",
    "suite_names",
    "validate",
]

FORMAT_VERSION = 2
"""Version of the chunk-file layout (2: content-addressed chunk names); part of the fingerprint and of every
chunk's key."""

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
    "mode": str,
    "critical": dict,
    "overrides": dict,
    "placeholders": dict,
}
_REQUIRED = ["controllers", "adversaries", "scenarios", "episodes"]
MODES = ("grid", "critical")
"""The sweep modes: every start at every ratio, or every start's critical ratio by bisection."""
_PLACEHOLDER = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
_GRID_AXES = {"speed_ratio", "adversary", "controller", "k"}


@dataclass(frozen=True)
class BenchConfig:
    """A validated sweep grid (see the module docstring for the keys).

    In critical mode ``speed_ratios`` is the probe grid of ``critical`` and ``episodes`` the starts per cell.
    """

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
    mode: str = "grid"
    critical: CriticalSettings | None = None
    placeholders: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The config as TOML-shaped plain data (``overrides`` with per-scenario sub-tables);
        :func:`parse_config` of it gives this config back."""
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
        if self.mode == "critical":
            assert self.critical is not None
            del d["speed_ratios"]  # the probe grid, derived from [critical]
            crit = d["critical"]
            crit["ratio_range"] = [crit.pop("ratio_min"), crit.pop("ratio_max")]
        else:
            del d["critical"]
        if not self.placeholders:
            del d["placeholders"]
        return d

    def spec(self, kind: str, index: int, scenario: str) -> str:
        """Controller (``kind="controller"``) or adversary spec ``index`` on ``scenario``, with the
        ``[placeholders]`` of that scenario substituted: the spec that runs and that the tables name."""
        raw = (self.controllers if kind == "controller" else self.adversaries)[index]
        values = self.placeholders.get(scenario, {})
        return _PLACEHOLDER.sub(lambda m: _placeholder_text(values[m.group(1)]), raw)

    def specs(self, kind: str, scenario: str) -> list[str]:
        """Every controller or adversary spec on ``scenario`` (:meth:`spec`), in config order."""
        n = len(self.controllers if kind == "controller" else self.adversaries)
        return [self.spec(kind, i, scenario) for i in range(n)]

    def fingerprint(self) -> str:
        """Hash of everything that determines the episodes and their chunking (not ``description``)."""
        d = self.to_dict()
        d.pop("description")
        d.pop("name")
        d.pop("bootstrap")  # tables only; they are recomputed on every run
        # a learned policy is named by its path; its checkpoint's content decides the episodes
        models = {
            spec: model_digest(m.group(1))
            for spec in self.controllers + self.adversaries
            if (m := _MODEL_IN_SPEC.search(spec))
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

    def groups(self) -> Iterator[tuple[int, int, int]]:
        """Indices ``(controller, adversary, scenario)`` in canonical order: a threshold each."""
        for ci in range(len(self.controllers)):
            for ai in range(len(self.adversaries)):
                for si in range(len(self.scenarios)):
                    yield ci, ai, si

    def cells(self) -> Iterator[tuple[int, int, int, int]]:
        """Cell indices ``(controller, adversary, scenario, ratio)`` in canonical order."""
        for ci, ai, si in self.groups():
            for ri in range(len(self.speed_ratios)):
                yield ci, ai, si, ri

    @property
    def n_chunks(self) -> int:
        """Chunks per cell (grid mode) or per (controller, adversary, scenario) (critical mode)."""
        return -(-self.episodes // self.chunk_size)

    @property
    def total_episodes(self) -> int:
        """Episodes of ``episodes.csv``: every start at every ratio (in critical mode: at every probe ratio;
        the bisection rounds run more, counted in ``meta.json``)."""
        cells = len(self.controllers) * len(self.adversaries) * len(self.scenarios) * len(self.speed_ratios)
        return cells * self.episodes


_MODEL_IN_SPEC = re.compile(r"(?:^|:)ppo:([^,]+)")
"""The model path of a ``ppo:PATH`` spec, also inside a wrapper such as ``nfsafe:ppo:PATH,layer=0.1``."""


def model_digest(path: str) -> str | None:
    """SHA-256 of the model file ``path`` resolves to (:func:`resolve_model_path`), None if none."""
    try:
        return hashlib.sha256(resolve_model_path(path, "").read_bytes()).hexdigest()
    except FileNotFoundError:
        return None


def _placeholder_text(value: Any) -> str:
    """A placeholder's value as it appears in a spec (``51980.0`` -> ``51980``)."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _parse_placeholders(raw: dict[str, Any], lists: dict[str, tuple[str, ...]]) -> dict[str, dict[str, Any]]:
    """The ``[placeholders]`` sub-tables, checked against the specs that use them."""
    for scen, table in raw.items():
        if scen not in lists["scenarios"] or not isinstance(table, dict):
            raise fail(f"[placeholders.{scen}] must be a table for a scenario in {lists['scenarios']}")
    used = {n for key in ("controllers", "adversaries") for v in lists[key] for n in _PLACEHOLDER.findall(v)}
    for scen in lists["scenarios"]:
        missing = sorted(used - set(raw.get(scen, {})))
        if missing:
            raise fail(f"placeholder(s) {missing} used in a spec but not set in [placeholders.{scen}]")
    return {k: dict(raw[k]) for k in lists["scenarios"] if k in raw}


def parse_config(raw: dict[str, Any], name: str = "custom") -> BenchConfig:
    """Check the shape of a config mapping (keys, types, ranges) and build a :class:`BenchConfig`.

    Does not construct controllers, adversaries or scenarios; :func:`validate` does.
    """
    if not isinstance(raw, dict):
        raise fail("expected a table of keys")
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise fail(f"unknown key(s) {unknown}; known keys: {sorted(_KEYS)}")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise fail(f"missing key(s) {missing}")
    for key, typ in _KEYS.items():
        if key in raw:
            val = raw[key]
            ok = isinstance(val, typ) and not (typ is int and isinstance(val, bool))
            if not ok:
                raise fail(f"{key!r} must be a {typ.__name__}, got {type(val).__name__} {val!r}")
    lists: dict[str, tuple[str, ...]] = {}
    for key in ("controllers", "adversaries", "scenarios"):
        vals = raw[key]
        if not vals:
            raise fail(f"{key!r} is empty: the grid needs at least one entry")
        if not all(isinstance(v, str) and v.strip() for v in vals):
            raise fail(f"{key!r} must be a list of non-empty strings, got {vals!r}")
        vals = [v.strip() for v in vals]
        if len(set(vals)) != len(vals):
            raise fail(f"{key!r} has duplicate entries: {vals!r}")
        lists[key] = tuple(vals)
    mode = raw.get("mode", "grid")
    if mode not in MODES:
        raise fail(f"'mode' must be one of {list(MODES)}, got {mode!r}")
    critical: CriticalSettings | None = None
    if mode == "critical":
        if "speed_ratios" in raw:
            raise fail("critical mode takes no 'speed_ratios': its probe ratios come from [critical]")
        critical = parse_critical(raw.get("critical", {}))
        ratios = list(critical.grid)
    else:
        if "critical" in raw:
            raise fail('[critical] applies to mode = "critical" only')
        if "speed_ratios" not in raw:
            raise fail("missing key(s) ['speed_ratios']")
        ratios = parse_speed_ratios(raw["speed_ratios"])
    placeholders = _parse_placeholders(raw.get("placeholders", {}), lists)
    episodes = raw["episodes"]
    if not 1 <= episodes <= SEED_STRIDE:
        raise fail(f"'episodes' must be between 1 and {SEED_STRIDE}, got {episodes}")
    seed = raw.get("seed", 0)
    if seed < 0 or seed > (2**62) // SEED_STRIDE:
        raise fail(f"'seed' must be a non-negative integer below {(2**62) // SEED_STRIDE}, got {seed}")
    chunk = raw.get("chunk_size", 256)
    if chunk < 1:
        raise fail(f"'chunk_size' must be >= 1, got {chunk}")
    boot = raw.get("bootstrap", 300)
    if boot < 0:
        raise fail(f"'bootstrap' must be >= 0, got {boot}")
    common: dict[str, Any] = {}
    specific: dict[str, dict[str, Any]] = {}
    for key, val in raw.get("overrides", {}).items():
        if isinstance(val, dict):
            if key not in lists["scenarios"]:
                raise fail(
                    f"[overrides.{key}] names a scenario that is not in 'scenarios' {lists['scenarios']}"
                )
            for k2 in val:
                if isinstance(val[k2], dict):
                    raise fail(f"[overrides.{key}.{k2}]: overrides nest one level only")
            specific[key] = dict(val)
        else:
            common[key] = val
    for where, ov in [("overrides", common)] + [(f"overrides.{k}", v) for k, v in specific.items()]:
        bad = sorted(set(ov) & _GRID_AXES)
        if bad:
            raise fail(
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
        mode=mode,
        critical=critical,
        placeholders=placeholders,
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
    """Read and shape-check a TOML config file; a bare name (no ``/``, no ``.toml``) is a packaged suite. The
    file's folder is searched for plug-in modules (:func:`navgame.registry.add_search_path`)."""
    text = os.fspath(path)
    if isinstance(path, str) and "/" not in text and os.sep not in text and not text.endswith(".toml"):
        return load_suite(text)
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"bench config {str(p)!r} not found; see benchmarks/default.toml for an example, "
            f"or name a packaged suite ({', '.join(suite_names())})"
        )
    registry.add_search_path(p.parent)  # `chaser:Chaser` finds chaser.py beside the config, from any folder
    return _parse_toml(p.read_text(), str(p), p.stem)


def validate(cfg: BenchConfig) -> None:
    """Construct every controller, adversary and scenario (at every ratio) once; errors name the entry.

    Raises :class:`ValueError` before any episode runs.
    """
    for name in cfg.scenarios:
        for spec in cfg.specs("controller", name):
            try:
                make_controller(spec)
            except Exception as exc:  # noqa: BLE001 - re-raised with the entry named
                raise fail(f"controller {spec!r}: {exc}") from exc
        for spec in cfg.specs("adversary", name):
            try:
                make_adversary(spec)
            except Exception as exc:  # noqa: BLE001
                raise fail(f"adversary {spec!r}: {exc}") from exc
    for name in cfg.scenarios:
        kw = cfg.scenario_kwargs(name)
        for r in cfg.speed_ratios:
            try:
                sc = scenarios.make(name, speed_ratio=r, **kw)
            except Exception as exc:  # noqa: BLE001
                raise fail(f"scenario {name!r} with overrides {kw} at speed ratio {r:g}: {exc}") from exc
        try:
            sc.sample_start([cfg.seed * SEED_STRIDE])
        except Exception as exc:  # noqa: BLE001
            raise fail(f"scenario {name!r}: cannot sample a start: {exc}") from exc
        # a learned policy must fit the scenario (its observation size): one step of one world tells
        for kind, specs in (
            ("controller", cfg.specs("controller", name)),
            ("adversary", cfg.specs("adversary", name)),
        ):
            for spec in specs:
                if not spec.startswith("ppo:"):
                    continue
                try:
                    rollout(sc, spec if kind == "controller" else None, spec if kind == "adversary" else None,
                            [cfg.seed * SEED_STRIDE], max_steps=1)  # fmt: skip
                except ValueError as exc:
                    raise fail(f"{kind} {spec!r} on scenario {name!r}: {exc}") from exc
