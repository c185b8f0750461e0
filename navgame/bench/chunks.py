"""The sweep's units of work and how one runs: grid chunks and critical-ratio chunks.

==================  ====================================================================================
chunk               what it runs, what it returns
==================  ====================================================================================
:class:`Chunk`      grid mode: episodes ``[start, stop)`` of one cell (controller, adversary, scenario,
                    ratio) in one batch; its ``episodes.csv`` rows (file ``g-<key>.csv``)
:class:`CritChunk`  critical mode: starts ``[start, stop)`` of one (controller, adversary, scenario), their
                    whole bisection (:func:`navgame.bench.critical.bisect_critical_ratios`, one batch per
                    round, every world at its own ratio); its ``critical.csv`` rows (file
                    ``k-<key>.starts``, written first) and its probe-grid ``episodes.csv`` rows
                    (``k-<key>.csv``, written last: the chunk is finished when it exists)
==================  ====================================================================================

Files are named by :func:`chunk_key`, a digest of what decides their episodes (content addressing).
Starts are independent (each world depends only on its seed and its speed cap), so the rows do not depend on
the chunking or on which worker runs a chunk. :func:`run_chunk` runs either kind and returns its files'
texts in writing order.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import re
from dataclasses import asdict, dataclass, fields
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.bench.config import FORMAT_VERSION, SEED_STRIDE, BenchConfig, model_digest
from navgame.bench.critical import CriticalRatios, Status, bisect_critical_ratios
from navgame.bench.ratios import CriticalSettings
from navgame.bench.tables import csv_text, episode_rows, fmt_float
from navgame.game import scenarios
from navgame.game.rollout import Episodes, rollout
from navgame.game.scenarios import Scenario
from navgame.policies import Adversary, Controller, make_adversary, make_controller
from navgame.provenance import BENCHMARK_VERSION, code_digest
from navgame.sim import CAPTURE

__all__ = [
    "Chunk",
    "CritChunk",
    "chunks_of",
    "chunk_key",
    "spec_digests",
    "simulate_chunk",
    "critical_ratios",
    "simulate_critical_chunk",
    "run_chunk",
]


@dataclass(frozen=True)
class _Work:
    """What every chunk has: its index in its cell, its starts ``[start, stop)``, its file and specs."""

    index: int
    start: int
    stop: int
    file: str
    controller: str
    adversary: str
    scenario: str
    overrides: dict[str, Any]
    seed: int


@dataclass(frozen=True)
class Chunk(_Work):
    """Grid mode: episodes ``[start, stop)`` of one cell at ``speed_ratio``, written to ``chunks/<file>``."""

    cell: tuple[int, int, int, int] = (0, 0, 0, 0)
    speed_ratio: float = 1.0

    @property
    def files(self) -> tuple[str, ...]:
        """The chunk's files in writing order (the last one marks it finished)."""
        return (self.file,)

    @property
    def rows(self) -> tuple[int, ...]:
        """Rows expected in each of :attr:`files`."""
        return (self.stop - self.start,)


@dataclass(frozen=True)
class CritChunk(_Work):
    """Critical mode: the bisection of starts ``[start, stop)`` of one (controller, adversary, scenario)."""

    group: tuple[int, int, int] = (0, 0, 0)
    settings: CriticalSettings = CriticalSettings()

    @property
    def files(self) -> tuple[str, ...]:
        """``(critical rows file, probe episodes file)``: written in this order, the last marks it finished."""
        return (self.file[: -len(".csv")] + ".starts", self.file)

    @property
    def rows(self) -> tuple[int, ...]:
        """Rows expected in each of :attr:`files`: one per start, one per start and probe ratio."""
        n = self.stop - self.start
        return (n, n * self.settings.probes)


_MODEL_IN_SPEC_ALL = re.compile(r"(?:^|[:|+=])ppo:([^,|+]+)")
"""Every model path of a spec: ``ppo:PATH``, also inside a wrapper or a union's or portfolio's members."""


def spec_digests(spec: str) -> dict[str, str | None]:
    """What decides a spec's episodes besides the package's own code: the SHA-256 of every model file it names
    (``ppo:PATH``, also inside a wrapper or a union's members) and of the source of a plug-in module it names
    (``package.module:Class``), by path or module name (None: not found)."""
    out: dict[str, str | None] = {}
    for path in _MODEL_IN_SPEC_ALL.findall(spec):
        out[path] = model_digest(path)
    for part in re.split(r"[|+]", spec):
        head = part.split(":", 1)[0]
        if "." in head and ":" in part and not head.endswith((".zip", ".json")):
            try:
                found = importlib.util.find_spec(head)
            except (ImportError, ValueError):
                found = None
            origin = getattr(found, "origin", None)
            out[head] = (
                hashlib.sha256(Path(origin).read_bytes()).hexdigest()
                if origin and Path(origin).is_file()
                else None
            )
    return out


def chunk_key(
    controller: str,
    adversary: str,
    scenario: str,
    overrides: dict[str, Any],
    seed: int,
    start: int,
    stop: int,
    at: float | CriticalSettings,
    code: str,
) -> str:
    """The name of a chunk's files: a digest of its cell (specs, scenario and overrides, seed, episode range,
    ratio or critical settings), the benchmark's and chunk format's versions, ``code`` (the source that decides
    an episode, :func:`navgame.provenance.code_digest`) and the files its specs name (models, plug-in
    modules: :func:`spec_digests`). Equal keys mean equal episodes; so a reordered config
    reuses every chunk, and a changed policy, model or simulator recomputes the chunks it decides."""
    blob = {
        "format": FORMAT_VERSION,
        "benchmark": BENCHMARK_VERSION,
        "code": code,
        "controller": controller,
        "adversary": adversary,
        "scenario": scenario,
        "overrides": overrides,
        "seed": int(seed),
        "episodes": [int(start), int(stop)],
        "at": repr(float(at)) if isinstance(at, int | float) else asdict(at),
        "files": {**spec_digests(controller), **spec_digests(adversary)},
    }
    digest = hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()[:20]
    return f"{'g' if isinstance(at, int | float) else 'k'}-{digest}"


def chunks_of(cfg: BenchConfig) -> list[Chunk] | list[CritChunk]:
    """Every chunk of the sweep, in canonical order (grid or critical chunks, by ``cfg.mode``); each named by
    :func:`chunk_key`."""
    code = code_digest()

    def key(
        ctrl: str, adv: str, scen: str, kw: dict[str, Any], seed: int, start: int, stop: int, at: Any
    ) -> str:
        return chunk_key(ctrl, adv, scen, kw, seed, start, stop, at, code)

    spans = [
        (j, j * cfg.chunk_size, min(cfg.episodes, (j + 1) * cfg.chunk_size)) for j in range(cfg.n_chunks)
    ]
    if cfg.mode == "critical":
        assert cfg.critical is not None
        crit: list[CritChunk] = []
        for ci, ai, si in cfg.groups():
            scen = cfg.scenarios[si]
            ctrl, adv = cfg.spec("controller", ci, scen), cfg.spec("adversary", ai, scen)
            for j, start, stop in spans:
                kw = cfg.scenario_kwargs(scen)
                name = key(ctrl, adv, scen, kw, cfg.seed, start, stop, cfg.critical) + ".csv"
                crit.append(
                    CritChunk(j, start, stop, name, ctrl, adv, scen, kw, cfg.seed, (ci, ai, si), cfg.critical)
                )
        return crit
    out: list[Chunk] = []
    for cell in cfg.cells():
        ci, ai, si, ri = cell
        scen = cfg.scenarios[si]
        ctrl, adv = cfg.spec("controller", ci, scen), cfg.spec("adversary", ai, scen)
        for j, start, stop in spans:
            ratio = cfg.speed_ratios[ri]
            name = key(ctrl, adv, scen, cfg.scenario_kwargs(scen), cfg.seed, start, stop, ratio) + ".csv"
            out.append(
                Chunk(j, start, stop, name, ctrl, adv, scen, cfg.scenario_kwargs(scen), cfg.seed, cell, ratio)
            )
    return out


@cache
def _controller(spec: str) -> Controller:
    """Controllers are built once per process (a PPO checkpoint loads once)."""
    return make_controller(spec)


@cache
def _adversary(spec: str) -> Adversary:
    """Adversaries are built once per process."""
    return make_adversary(spec)


def simulate_chunk(ch: Chunk) -> str:
    """Run one grid chunk's episodes through :func:`navgame.game.rollout.rollout` (one batch, the chunk's ratio
    as every world's obstacle speed cap ``v_robot_max / ratio``: the one mechanism of the ratio) and return its
    CSV rows (``EPISODE_COLUMNS``, no header)."""
    sc = scenarios.make(ch.scenario, **ch.overrides)
    episodes = np.arange(ch.start, ch.stop, dtype=np.int64)
    seeds = ch.seed * SEED_STRIDE + episodes
    ratios = np.full(seeds.size, ch.speed_ratio)
    caps = sc.params.v_robot_max / ratios  # the ratio as per-world caps, as in critical mode and the envs
    ep = rollout(sc, _controller(ch.controller), _adversary(ch.adversary), seeds, v_obstacle_max=caps)
    return csv_text(None, episode_rows(ch.controller, ch.adversary, ch.scenario, ratios, episodes, ep))


def critical_ratios(
    scenario: Scenario,
    controller: Controller,
    adversary: Adversary,
    seeds: NDArray[np.int64],
    settings: CriticalSettings,
) -> tuple[CriticalRatios, NDArray[np.float64], Episodes, dict[int, int]]:
    """Bisect the critical ratio of every start ``seeds`` (:func:`navgame.bench.critical.bisect_critical_ratios`)
    with one :func:`rollout` batch per round, the obstacles' cap ``v_robot_max / ratio`` per world.

    Returns the :class:`CriticalRatios`, the probe round's ratios and :class:`Episodes` (world ``b`` ran
    ``seeds[b // probes]`` at ``ratios[b]``) and the number of episodes each seed ran.
    """
    v_robot = scenario.params.v_robot_max
    probe: list[tuple[NDArray[np.float64], Episodes]] = []
    evaluations: dict[int, int] = {}

    def run(s: NDArray[np.int64], ratios: NDArray[np.float64]) -> NDArray[np.bool_]:
        ep = rollout(scenario, controller, adversary, s, v_obstacle_max=v_robot / ratios)
        if not probe:
            probe.append((ratios.copy(), ep))  # the first call is the probe grid
        for x in s.tolist():
            evaluations[x] = evaluations.get(x, 0) + 1
        return np.asarray(ep.outcome == CAPTURE)

    st = settings
    cr = bisect_critical_ratios(run, seeds, st.ratio_min, st.ratio_max, st.rtol, st.probes)
    return cr, probe[0][0], probe[0][1], evaluations


def simulate_critical_chunk(ch: CritChunk) -> tuple[str, str]:
    """Bisect the critical ratio of every start of ``ch`` (:func:`critical_ratios`) and return ``(critical
    rows, probe-grid episode rows)`` as CSV text (``CRITICAL_COLUMNS``, ``EPISODE_COLUMNS``; no header;
    episodes ordered by ratio, then episode)."""
    sc = scenarios.make(ch.scenario, **ch.overrides)
    episodes = np.arange(ch.start, ch.stop, dtype=np.int64)
    seeds = ch.seed * SEED_STRIDE + episodes
    cr, ratios, ep, evaluations = critical_ratios(
        sc, _controller(ch.controller), _adversary(ch.adversary), seeds, ch.settings
    )
    cell = [ch.controller, ch.adversary, ch.scenario]
    crit = []
    for i in range(cr.n):
        vals = [fmt_float(v) for v in (cr.lower[i], cr.upper[i], cr.estimate[i])]
        s = int(cr.seeds[i])
        crit.append([*cell, int(episodes[i]), s, Status(int(cr.status[i])).name, *vals, evaluations[s]])
    order = np.lexsort((ep.seeds, ratios))  # by ratio, then episode
    sub = Episodes(**{f.name: getattr(ep, f.name)[order] for f in fields(ep)})
    eps = sub.seeds - ch.seed * SEED_STRIDE
    rows = episode_rows(ch.controller, ch.adversary, ch.scenario, ratios[order], eps, sub)
    return csv_text(None, crit), csv_text(None, rows)


def run_chunk(ch: Chunk | CritChunk) -> tuple[str, ...]:
    """The texts of a chunk's files (:attr:`Chunk.files` order), grid or critical."""
    if isinstance(ch, CritChunk):
        return simulate_critical_chunk(ch)
    return (simulate_chunk(ch),)
