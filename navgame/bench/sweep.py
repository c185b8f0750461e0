"""``navgame bench``: the capture-failure sweep, resumable, deterministic, in parallel over the cores.

A sweep runs every *cell* (controller x adversary x scenario x speed ratio) for ``episodes`` episodes. Episode
``e`` of every cell starts from the scenario's seeded random valid start with seed ``seed * 1_000_000 + e``,
so cells of one scenario share their starts across adversaries, controllers and ratios (paired
comparisons). Each world's outcome depends only on its seed, never on the batch it runs in.

==========================  ===============================================================================
command                     what it does
==========================  ===============================================================================
``navgame bench --quick``   the quick suite (``benchmarks/quick.toml``): every adversary, 6 ratios, a few
                            minutes on 2 cores; writes ``runs/bench-quick``
``navgame bench``           the full default suite (``benchmarks/default.toml``); writes ``runs/bench``
``--config FILE``           a TOML grid (keys below); output ``runs/bench-NAME`` by default
``--out DIR``               output directory
``--jobs N``                worker processes (default: all cores)
``--seed S``                base seed (overrides the config's ``seed``)
``--force``                 discard DIR's chunks when its config differs
==========================  ===============================================================================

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

Output files in DIR
-------------------

``episodes.csv`` — one row per episode, in canonical order (config order of controller, adversary, scenario,
ratio, then episode):

==================  =======================================================================================
column              meaning
==================  =======================================================================================
controller          controller spec as written in the config
adversary           adversary spec as written in the config
scenario            scenario name
speed_ratio         ``v_robot_max / v_obstacle_max``
episode             episode index ``e`` within the cell (0 .. episodes-1)
seed                the world's seed, ``seed * 1_000_000 + e``
outcome             ``capture``, ``collision`` (robot entered an obstacle or left the workspace) or
                    ``timeout`` (neither within the horizon: blocked)
steps               simulator steps taken
time_to_capture     simulated time of capture; NaN unless ``outcome == capture``
min_clearance       smallest distance from the robot to any obstacle surface or the boundary (<= 0 on
                    collision)
final_phi           navigation function value (at the scenario's ``report_k``) at the end; 1 on collision
==================  =======================================================================================

``summary.csv`` — one row per cell (controller, adversary, scenario, speed_ratio as above):

==========================================  ===============================================================
column                                      meaning
==========================================  ===============================================================
episodes                                    episodes in the cell
captures, collisions, timeouts              outcome counts
capture_rate, capture_lo, capture_hi        capture fraction and its Wilson 95 % interval
collision_rate, collision_lo, collision_hi  collision fraction and its Wilson 95 % interval
timeout_rate, timeout_lo, timeout_hi        timeout fraction and its Wilson 95 % interval
median_time_to_capture                      median simulated time over captured episodes; NaN if none
==========================================  ===============================================================

``thresholds.csv`` — one row per (controller, adversary, scenario); method in :mod:`navgame.bench.stats`:

==================  =======================================================================================
column              meaning
==================  =======================================================================================
episodes            episodes over all ratios
ratio_min           smallest speed ratio of the sweep
ratio_max           largest speed ratio of the sweep
status              ``crossed``; ``always captures`` (capture rate > 50 % at every ratio: the threshold is
                    below ``ratio_min``, not reached); ``never captures`` (< 50 % everywhere: above
                    ``ratio_max``)
threshold           speed ratio at which the fitted capture probability is 50 % (logistic maximum-
                    likelihood fit in log speed ratio over every episode); NaN unless crossed
ci_low, ci_high     bootstrap 95 % percentile interval (episodes resampled within each ratio); ``0`` /
                    ``inf`` where it extends beyond the sweep; NaN unless crossed
slope               logistic slope per unit of log speed ratio (negative: capture gets rarer with speed)
note                special cases in words (separated outcomes, non-monotone rates, open interval)
==================  =======================================================================================

``capture_vs_ratio.png``, ``collision_vs_ratio.png`` (panels: rows scenario, columns controller; one line per
adversary with its Wilson band; thresholds as vertical lines with their interval shaded), ``report.md``,
``meta.json`` (versions, config, seeds, wall time, episodes/s of each invocation), ``config.json`` (the
config and its fingerprint), ``chunks/`` (one CSV per finished chunk).

Resuming: work is split into chunks (cell x chunk index), each written atomically when finished. Running the
same command again skips finished chunks and produces the same tables; ``episodes.csv`` is byte-identical
whatever ``--jobs`` is or how often the sweep was interrupted (even by SIGKILL). ``config.json`` holds the
config's fingerprint: running a different config (or ``--seed``) into the same DIR is an error (use a new
``--out`` or ``--force``). A change of the simulator's *code* only warns (finished chunks are reused), since
the fingerprint cannot tell a bug fix from a refactoring; recompute with ``--force`` after a fix that
changes outcomes.
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import io
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from navgame import provenance

__all__ = [
    "DEFAULT_CONFIG",
    "QUICK_CONFIG",
    "EPISODE_COLUMNS",
    "SUMMARY_COLUMNS",
    "THRESHOLD_COLUMNS",
    "BenchConfig",
    "load_config",
    "parse_config",
    "validate",
    "run_sweep",
    "add_arguments",
    "run",
]

FORMAT_VERSION = 1
SEED_STRIDE = 1_000_000
"""Episode ``e`` runs with seed ``seed * SEED_STRIDE + e``; hence at most this many episodes per cell."""

EPISODE_COLUMNS = [
    "controller", "adversary", "scenario", "speed_ratio", "episode", "seed", "outcome", "steps",
    "time_to_capture", "min_clearance", "final_phi",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "controller", "adversary", "scenario", "speed_ratio", "episodes", "captures", "collisions", "timeouts",
    "capture_rate", "capture_lo", "capture_hi", "collision_rate", "collision_lo", "collision_hi",
    "timeout_rate", "timeout_lo", "timeout_hi", "median_time_to_capture",
]  # fmt: skip
THRESHOLD_COLUMNS = [
    "controller", "adversary", "scenario", "episodes", "ratio_min", "ratio_max", "status", "threshold",
    "ci_low", "ci_high", "slope", "note",
]  # fmt: skip

ADVERSARY_SET = ["static", "oscillate:amplitude=0.2", "swarm:nu1=3,nu2=5", "blocker", "random"]

DEFAULT_CONFIG: dict[str, Any] = {
    "name": "default",
    "description": "Full suite: every scripted adversary against navfn at a small k (2, swarm4's calibrated "
    "value), a practical k (10) and a large certified-like k (1000), and the potential-field and greedy "
    "baselines; speed ratios 1 to 4; 200 episodes per cell.",
    "controllers": ["navfn:k=2", "navfn:k=10", "navfn:k=1000", "potential_field", "greedy"],
    "adversaries": ADVERSARY_SET,
    "scenarios": ["fig4", "swarm4", "fig3"],
    "speed_ratios": [1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 3.0, 3.5, 4.0],
    "episodes": 200,
    "seed": 0,
    "chunk_size": 256,
    "bootstrap": 300,
    "overrides": {"horizon": 1200},
}
"""The full default suite (``benchmarks/default.toml`` is a copy to edit)."""

QUICK_CONFIG: dict[str, Any] = {
    "name": "quick",
    "description": "Quick suite: every scripted adversary against navfn at k = 2, 10 and 1000 and the greedy "
    "baseline on the swarm4 and fig4 scenarios; 6 speed ratios, 40 episodes per cell.",
    "controllers": ["navfn:k=2", "navfn:k=10", "navfn:k=1000", "greedy"],
    "adversaries": ADVERSARY_SET,
    "scenarios": ["swarm4", "fig4"],
    "speed_ratios": [1.0, 1.5, 2.0, 2.5, 3.0, 4.0],
    "episodes": 40,
    "seed": 0,
    "chunk_size": 256,
    "bootstrap": 300,
    "overrides": {"horizon": 1200},
}
"""The quick suite (``benchmarks/quick.toml`` is a copy to edit)."""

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


# ---------------------------------------------------------------------------------------------- config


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
        from navgame import __version__

        d = self.to_dict()
        d.pop("description")
        d.pop("name")
        d.pop("bootstrap")  # tables only; they are recomputed on every run
        # a learned policy is named by its path; its checkpoint's content decides the episodes
        models = {spec: _file_digest(spec[4:]) for spec in self.controllers + self.adversaries
                  if spec.startswith("ppo:")}  # fmt: skip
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
    """SHA-256 of the model file ``path`` resolves to (:func:`navgame.registry.resolve_model_path`), None if none."""
    from navgame.policies.learned import resolve_model_path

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


def load_config(path: str | os.PathLike[str]) -> BenchConfig:
    """Read and shape-check a TOML config file (see the module docstring)."""
    import tomllib

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"bench config {str(p)!r} not found; see benchmarks/default.toml for an example"
        )
    try:
        raw = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"bench config {str(p)!r} is not valid TOML: {exc}") from exc
    return parse_config(raw, name=p.stem)


def validate(cfg: BenchConfig) -> None:
    """Construct every controller, adversary and scenario (at every ratio) once; errors name the entry.

    Raises :class:`ValueError` before any episode runs.
    """
    from navgame.game import scenarios
    from navgame.policies import make_adversary, make_controller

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


# ------------------------------------------------------------------------------------------ the work


@dataclass(frozen=True)
class Chunk:
    """One unit of work: episodes ``[start, stop)`` of one cell, written to ``chunks/<file>``."""

    cell: tuple[int, int, int, int]
    index: int
    start: int
    stop: int
    file: str
    controller: str
    adversary: str
    scenario: str
    speed_ratio: float
    overrides: dict[str, Any]
    seed: int


def chunks_of(cfg: BenchConfig) -> list[Chunk]:
    """Every chunk of the sweep, in canonical order."""
    out = []
    for cell in cfg.cells():
        ci, ai, si, ri = cell
        for j in range(cfg.n_chunks):
            start = j * cfg.chunk_size
            stop = min(cfg.episodes, start + cfg.chunk_size)
            out.append(
                Chunk(
                    cell=cell,
                    index=j,
                    start=start,
                    stop=stop,
                    file=f"c{ci:02d}-a{ai:02d}-s{si:02d}-r{ri:02d}-{j:05d}.csv",
                    controller=cfg.controllers[ci],
                    adversary=cfg.adversaries[ai],
                    scenario=cfg.scenarios[si],
                    speed_ratio=cfg.speed_ratios[ri],
                    overrides=cfg.scenario_kwargs(cfg.scenarios[si]),
                    seed=cfg.seed,
                )
            )
    return out


def _fmt(x: float) -> str:
    return repr(float(x))


_CACHE: dict[str, Any] = {}


def _cached(kind: str, spec: str) -> Any:
    """Controllers and adversaries are rebuilt per process at most once (a PPO checkpoint loads once)."""
    from navgame.policies import make_adversary, make_controller

    key = f"{kind}\0{spec}"
    if key not in _CACHE:
        _CACHE[key] = make_controller(spec) if kind == "controller" else make_adversary(spec)
    return _CACHE[key]


def simulate_chunk(ch: Chunk) -> str:
    """Run one chunk's episodes in one :class:`~navgame.sim.batch.BatchSim` and return its CSV rows (no header)."""
    import numpy as np

    from navgame.game import scenarios
    from navgame.game.rollout import rollout
    from navgame.sim import CAPTURE, OUTCOME_NAMES

    sc = scenarios.make(ch.scenario, speed_ratio=ch.speed_ratio, **ch.overrides)
    ctrl = _cached("controller", ch.controller)
    adv = _cached("adversary", ch.adversary)
    episodes = np.arange(ch.start, ch.stop, dtype=np.int64)
    seeds = ch.seed * SEED_STRIDE + episodes
    state = rollout(sc, ctrl, adv, seeds)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for b in range(len(seeds)):
        oc = int(state.outcome[b])
        w.writerow([
            ch.controller, ch.adversary, ch.scenario, _fmt(ch.speed_ratio), int(episodes[b]), int(seeds[b]),
            OUTCOME_NAMES[oc], int(state.steps[b]), _fmt(state.t[b]) if oc == CAPTURE else "nan",
            _fmt(state.min_clearance[b]), _fmt(state.phi[b]),
        ])  # fmt: skip
    return buf.getvalue()


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _run_chunk(ch: Chunk, chunk_dir: str) -> tuple[str, int, float]:
    """Worker entry: simulate and write ``chunk_dir/<file>`` atomically; returns (file, episodes, seconds)."""
    t0 = time.perf_counter()
    text = simulate_chunk(ch)
    _atomic_write(Path(chunk_dir) / ch.file, text)
    return ch.file, ch.stop - ch.start, time.perf_counter() - t0


def _init_worker() -> None:
    """One numba thread per worker process: the parallelism is across processes."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # noqa: BLE001 - best effort  # pragma: no cover
        pass


# ------------------------------------------------------------------------------------------- tables


def _read_rows(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text)))


def compute_tables(cfg: BenchConfig, rows: list[list[str]]) -> tuple[list[list[str]], list[list[str]]]:
    """Summary rows and threshold rows (as CSV fields) from episode rows in canonical order."""
    import numpy as np

    from navgame.bench.stats import fit_threshold, wilson_interval

    col = {c: i for i, c in enumerate(EPISODE_COLUMNS)}
    groups: dict[tuple[str, str, str, float], list[list[str]]] = {}
    for r in rows:
        key = (r[col["controller"]], r[col["adversary"]], r[col["scenario"]], float(r[col["speed_ratio"]]))
        groups.setdefault(key, []).append(r)
    summary: list[list[str]] = []
    thresholds: list[list[str]] = []
    for ctrl in cfg.controllers:
        for adv in cfg.adversaries:
            for scen in cfg.scenarios:
                caps, ns = [], []
                for ratio in cfg.speed_ratios:
                    g = groups.get((ctrl, adv, scen, ratio), [])
                    n = len(g)
                    if n != cfg.episodes:
                        raise RuntimeError(f"cell {ctrl}/{adv}/{scen}/{ratio:g} has {n} episodes, expected "
                                           f"{cfg.episodes}")  # fmt: skip
                    oc = [r[col["outcome"]] for r in g]
                    counts = [oc.count("capture"), oc.count("collision"), oc.count("timeout")]
                    ttc = [float(r[col["time_to_capture"]]) for r in g if r[col["outcome"]] == "capture"]
                    med = float(np.median(ttc)) if ttc else math.nan
                    lo, hi = wilson_interval(counts, [n] * 3)
                    row = [ctrl, adv, scen, _fmt(ratio), str(n), *map(str, counts)]
                    for i in range(3):
                        row += [_fmt(counts[i] / n), _fmt(lo[i]), _fmt(hi[i])]
                    row.append(_fmt(med))
                    summary.append(row)
                    caps.append(counts[0])
                    ns.append(n)
                bseed = int.from_bytes(
                    hashlib.sha256(f"{cfg.seed}\0{ctrl}\0{adv}\0{scen}".encode()).digest()[:8], "little"
                )
                fit = fit_threshold(cfg.speed_ratios, caps, ns, n_boot=cfg.bootstrap, seed=bseed)
                thresholds.append([
                    ctrl, adv, scen, str(fit.episodes), _fmt(fit.ratio_min), _fmt(fit.ratio_max), fit.status,
                    _fmt(fit.threshold), _fmt(fit.ci_low), _fmt(fit.ci_high), _fmt(fit.slope), fit.note,
                ])  # fmt: skip
    return summary, thresholds


def _csv_text(header: list[str], rows: list[list[str]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


# -------------------------------------------------------------------------------------------- sweep


def _prepare_dir(cfg: BenchConfig, out: Path, force: bool) -> None:
    """Create DIR, or check that it belongs to the same config (``force``: start it afresh).

    ``config.json`` also records :func:`code_digest` from when DIR was started; resuming after the
    simulator's code changed is allowed (the fingerprint cannot tell a bug fix from a refactoring) but warned
    about, since finished chunks are reused as they are.
    """
    out.mkdir(parents=True, exist_ok=True)
    cfile = out / "config.json"
    fp = cfg.fingerprint()
    code = provenance.code_digest()
    if cfile.exists():
        try:
            old = json.loads(cfile.read_text())
            old_fp = old.get("fingerprint")
            old_code = old.get("code", code)
        except (json.JSONDecodeError, AttributeError):
            old_fp, old_code = None, code
        if old_fp == fp and old_code != code and any((out / "chunks").glob("*.csv")):
            print(
                f"navgame bench: warning: the simulator's code changed since {str(out)!r} was started "
                f"(code {old_code} -> {code}); its finished chunks are reused as they are. Use --force "
                "(or a new --out) to recompute everything with the current code.",
                file=sys.stderr,
            )
            code = old_code
        if old_fp != fp:
            if not force:
                raise ValueError(
                    f"{str(out)!r} holds a sweep with a different config (fingerprint {old_fp} != {fp}); "
                    "use a new --out DIR, or --force to discard its results"
                )
            shutil.rmtree(out / "chunks", ignore_errors=True)
            for name in ("episodes.csv", "summary.csv", "thresholds.csv", "meta.json", "report.md",
                         "capture_vs_ratio.png", "collision_vs_ratio.png"):  # fmt: skip
                (out / name).unlink(missing_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    for tmp in (out / "chunks").glob(".*.tmp"):  # left by a writer killed mid-write; never a finished chunk
        tmp.unlink(missing_ok=True)
    _atomic_write(
        cfile,
        json.dumps({"fingerprint": fp, "code": code, "config": cfg.to_dict()}, indent=2, sort_keys=True),
    )


def run_sweep(
    cfg: BenchConfig,
    out: str | os.PathLike[str],
    *,
    jobs: int | None = None,
    force: bool = False,
    progress: bool = True,
    plots: bool = True,
    after_chunk: Callable[[int], None] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Run (or resume) the sweep ``cfg`` into ``out`` and write every output file; returns the meta data.

    ``jobs`` worker processes (default ``os.cpu_count()``; 1 runs in this process). ``after_chunk(n)`` is
    called after the n-th chunk finished in this invocation (tests use it to interrupt a sweep).
    ``backend="ray"`` runs the chunks as Ray tasks (:mod:`navgame.bench.ray_backend`) on the cluster at
    ``address`` (default: a local Ray with ``jobs`` CPUs); the driver writes the chunk files, so the tables
    are the local backend's, row for row.
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if backend == "ray":
        from navgame.bench.ray_backend import require_ray

        require_ray()  # fail before any work
    t_start = time.time()
    outp = Path(out)
    validate(cfg)
    _prepare_dir(cfg, outp, force)
    chunk_dir = outp / "chunks"
    all_chunks = chunks_of(cfg)
    done = {p.name for p in chunk_dir.glob("*.csv")}
    todo = [c for c in all_chunks if c.file not in done]
    n_jobs = max(1, int(jobs if jobs is not None else (os.cpu_count() or 1)))
    n_jobs = min(n_jobs, max(1, len(todo)))
    ep_todo = sum(c.stop - c.start for c in todo)
    from tqdm import tqdm

    bar = tqdm(total=cfg.total_episodes, initial=cfg.total_episodes - ep_todo, unit="ep", desc=f"bench {cfg.name}",
               disable=not progress, dynamic_ncols=True, mininterval=0.5, smoothing=0.05)  # fmt: skip
    t_sim = time.time()
    finished = 0
    try:
        if todo and backend == "ray":
            from navgame.bench import ray_backend

            def _ray_done(i: int, text: str) -> None:
                nonlocal finished
                ch = todo[i]
                _atomic_write(chunk_dir / ch.file, text)
                bar.update(ch.stop - ch.start)
                finished += 1
                if after_chunk is not None:
                    after_chunk(finished)

            ray_backend.map_unordered(simulate_chunk, [(ch,) for ch in todo], address=address,
                                      num_cpus=jobs, on_result=_ray_done)  # fmt: skip
        elif todo:
            import numba

            # jobs=1: everything here. jobs>1: the first chunk here too, so that a cold numba cache is
            # compiled once (and written) before the workers start, instead of once per worker
            here = todo if n_jobs == 1 else todo[:1]
            threads = numba.get_num_threads()
            numba.set_num_threads(1)
            try:
                for ch in here:
                    _f, n, _s = _run_chunk(ch, str(chunk_dir))
                    bar.update(n)
                    finished += 1
                    if after_chunk is not None:
                        after_chunk(finished)
            finally:
                numba.set_num_threads(threads)
        if todo and backend != "ray" and n_jobs > 1 and len(todo) > 1:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            with ProcessPoolExecutor(max_workers=n_jobs, mp_context=ctx, initializer=_init_worker) as pool:
                pending: set[Future[tuple[str, int, float]]] = set()
                it = iter(todo[1:])
                try:
                    for ch in it:  # keep the queue short so an interrupt leaves little in flight
                        pending.add(pool.submit(_run_chunk, ch, str(chunk_dir)))
                        if len(pending) >= 2 * n_jobs:
                            break
                    while pending:
                        fin, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in fin:
                            _f, n, _s = fut.result()
                            bar.update(n)
                            finished += 1
                            if after_chunk is not None:
                                after_chunk(finished)
                        for ch in it:
                            pending.add(pool.submit(_run_chunk, ch, str(chunk_dir)))
                            if len(pending) >= 2 * n_jobs:
                                break
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
    finally:
        bar.close()
    sim_wall = time.time() - t_sim
    # ---- assemble in canonical order
    parts = []
    for ch in all_chunks:
        text = (chunk_dir / ch.file).read_text()
        if text.count("\n") != ch.stop - ch.start:
            raise RuntimeError(f"chunk {ch.file} has {text.count(chr(10))} rows, expected {ch.stop - ch.start}; "
                               "delete it and run again")  # fmt: skip
        parts.append(text)
    body = "".join(parts)
    episodes_text = _csv_text(EPISODE_COLUMNS, []) + body
    _atomic_write(outp / "episodes.csv", episodes_text)
    summary, thresholds = compute_tables(cfg, _read_rows(body))
    _atomic_write(outp / "summary.csv", _csv_text(SUMMARY_COLUMNS, summary))
    _atomic_write(outp / "thresholds.csv", _csv_text(THRESHOLD_COLUMNS, thresholds))
    # ---- meta
    meta_path = outp / "meta.json"
    history: list[dict[str, Any]] = []
    if meta_path.exists():
        try:
            history = list(json.loads(meta_path.read_text()).get("invocations", []))
        except (json.JSONDecodeError, AttributeError, TypeError):
            history = []
    wall = time.time() - t_start
    this = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t_start)),
        "wall_s": round(wall, 3),
        "sim_wall_s": round(sim_wall, 3),
        "jobs": n_jobs,
        "backend": backend if backend == "local" else f"ray ({address or 'local'})",
        "episodes_run": ep_todo,
        "episodes_reused": cfg.total_episodes - ep_todo,
        "episodes_per_s": round(ep_todo / sim_wall, 2) if ep_todo and sim_wall > 0 else None,
        "command": " ".join(sys.argv),
    }
    history.append(this)
    ran = [h for h in history if h.get("episodes_run")]
    tot_run = sum(h["episodes_run"] for h in ran)
    tot_sim = sum(h["sim_wall_s"] for h in ran)
    meta = {
        "name": cfg.name,
        "description": cfg.description,
        "fingerprint": cfg.fingerprint(),
        "code": provenance.code_digest(),
        "versions": provenance.versions(),
        "cpu_count": os.cpu_count(),
        "config": cfg.to_dict(),
        "seeds": {
            "base_seed": cfg.seed,
            "rule": f"episode e of every cell runs with seed base_seed * {SEED_STRIDE} + e",
            "first": cfg.seed * SEED_STRIDE,
            "last": cfg.seed * SEED_STRIDE + cfg.episodes - 1,
        },
        "episodes_total": cfg.total_episodes,
        "cells": cfg.total_episodes // cfg.episodes,
        "wall_s": this["wall_s"],
        "episodes_per_s": round(tot_run / tot_sim, 2) if tot_run and tot_sim > 0 else None,
        "invocations": history,
    }
    _atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
    if plots:
        from navgame.bench.plot import render

        render(outp)
    return meta


# ---------------------------------------------------------------------------------------------- CLI


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame bench``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the quick suite (a few minutes on 2 cores)")
    g.add_argument("--config", metavar="FILE", help="TOML grid (see benchmarks/default.toml)")
    p.add_argument("--out", metavar="DIR", help="output directory (default runs/bench or runs/bench-NAME)")
    p.add_argument(
        "--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)"
    )
    p.add_argument("--seed", type=int, default=None, metavar="S", help="base seed (overrides the config)")
    p.add_argument("--force", action="store_true", help="discard DIR's results if its config differs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local",
        help="run the chunks in local processes (default) or as Ray tasks (pip install -e '.[ray]')",
    )  # fmt: skip
    p.add_argument(
        "--address", default=None, help="Ray cluster address for --backend ray (default: local Ray)"
    )


def config_from_args(args: argparse.Namespace) -> BenchConfig:
    """The config named by ``--quick`` / ``--config`` (default: the full suite), with ``--seed`` applied."""
    if args.config:
        cfg = load_config(args.config)
    else:
        raw = copy.deepcopy(QUICK_CONFIG if args.quick else DEFAULT_CONFIG)
        cfg = parse_config(raw, name=raw["name"])
    if args.seed is not None:
        d = cfg.to_dict()
        d["seed"] = args.seed
        cfg = parse_config(d, name=cfg.name)
    return cfg


def run(args: argparse.Namespace) -> int:
    """``navgame bench``."""
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {args.jobs}")
    cfg = config_from_args(args)
    out = args.out or ("runs/bench" if cfg.name == "default" else f"runs/bench-{cfg.name}")
    print(f"navgame bench: {cfg.name}: {cfg.total_episodes} episodes "
          f"({cfg.total_episodes // cfg.episodes} cells x {cfg.episodes}) -> {out}", file=sys.stderr)  # fmt: skip
    if args.address and args.backend != "ray":
        raise ValueError("--address is for --backend ray")
    meta = run_sweep(cfg, out, jobs=args.jobs, force=args.force, progress=not args.no_progress,
                     backend=args.backend, address=args.address)  # fmt: skip
    last = meta["invocations"][-1]
    eps = last["episodes_per_s"]
    print(f"navgame bench: done in {last['wall_s']:.1f} s ({last['episodes_run']} episodes run, "
          f"{last['episodes_reused']} reused{f', {eps:.0f} episodes/s' if eps else ''}); "
          f"see {out}/report.md", file=sys.stderr)  # fmt: skip
    from navgame.bench.plot import threshold_lines

    for line in threshold_lines(Path(out)):
        print(line)
    return 0
