"""``navgame bench``: the capture-failure sweep, resumable, deterministic, in parallel over the cores.

A sweep runs every *cell* (controller x adversary x scenario x speed ratio) for ``episodes`` episodes. Episode
``e`` of every cell starts from the scenario's seeded random valid start with seed ``seed * 1_000_000 + e``,
so cells of one scenario share their starts across adversaries, controllers and ratios (paired
comparisons). Each world's outcome depends only on its seed, never on the batch it runs in.

==========================  ===============================================================================
command                     what it does
==========================  ===============================================================================
``navgame bench --quick``   the quick suite (packaged ``quick``): every adversary, 6 ratios, a few minutes
                            on 2 cores; writes ``runs/bench-quick``
``navgame bench``           the full default suite (packaged ``default``); writes ``runs/bench``
``--config FILE``           a TOML grid (:mod:`navgame.bench.config`); output ``runs/bench-NAME`` by default
``--config NAME``           a packaged suite: ``quick``, ``default``, ``baselines``
``--out DIR``               output directory
``--jobs N``                worker processes (default: all cores)
``--seed S``                base seed (overrides the config's ``seed``)
``--force``                 discard DIR's chunks when its config differs
==========================  ===============================================================================

The config keys and the packaged suites: :mod:`navgame.bench.config`.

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
ci_low, ci_high     bootstrap 95 % percentile interval (starts resampled, the same at every ratio); ``0``
                    / ``inf`` where it extends beyond the sweep; NaN unless crossed
slope               logistic slope per unit of log speed ratio (negative: capture gets rarer with speed)
note                special cases in words (separated outcomes, non-monotone rates, open interval)
==================  =======================================================================================

``capture_vs_ratio.png``, ``collision_vs_ratio.png`` (panels: rows scenario, columns controller; one line per
adversary with its Wilson band; thresholds as vertical lines with their interval shaded), ``report.md``,
``meta.json`` (versions, ``benchmark_version``, code digest, config, seeds, wall time, episodes/s of each
invocation), ``config.json`` (the config and its fingerprint), ``chunks/`` (one CSV per finished chunk).
:func:`run_sweep` writes the CSVs and the JSON files; the command then draws the PNGs
(:mod:`navgame.viz.bench_plots`) and writes ``report.md`` (:mod:`navgame.bench.report`), as ``navgame plot
DIR`` does again from the CSVs.

Resuming: work is split into chunks (cell x chunk index), each written atomically when finished. Running the
same command again skips finished chunks and produces the same tables; ``episodes.csv`` is byte-identical
whatever ``--jobs`` is or how often the sweep was interrupted (even by SIGKILL). ``config.json`` holds the
config's fingerprint: running a different config (or ``--seed``) into the same DIR is an error (use a new
``--out`` or ``--force``). A change of the simulator's *code* only warns (finished chunks are reused), since
the fingerprint cannot tell a bug fix from a refactoring; recompute with ``--force`` after a fix that
changes outcomes.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from navgame.bench.config import SEED_STRIDE, BenchConfig, validate
from navgame.bench.executors import make_executor
from navgame.bench.files import atomic_write
from navgame.bench.tables import (
    EPISODE_COLUMNS,
    SUMMARY_COLUMNS,
    THRESHOLD_COLUMNS,
    compute_tables,
    csv_text,
    fmt_float,
    parse_rows,
)
from navgame.game import scenarios
from navgame.game.rollout import rollout
from navgame.policies import Adversary, Controller, make_adversary, make_controller
from navgame.provenance import BENCHMARK_VERSION, code_digest, versions
from navgame.sim import CAPTURE, OUTCOME_NAMES

__all__ = ["OUTPUT_FILES", "Chunk", "chunks_of", "simulate_chunk", "run_sweep"]

OUTPUT_FILES = (
    "episodes.csv",
    "summary.csv",
    "thresholds.csv",
    "meta.json",
    "report.md",
    "capture_vs_ratio.png",
    "collision_vs_ratio.png",
)
"""The files of DIR besides ``config.json`` and ``chunks/`` (``--force`` deletes them)."""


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


@cache
def _controller(spec: str) -> Controller:
    """Controllers are built once per process (a PPO checkpoint loads once)."""
    return make_controller(spec)


@cache
def _adversary(spec: str) -> Adversary:
    """Adversaries are built once per process."""
    return make_adversary(spec)


def simulate_chunk(ch: Chunk) -> str:
    """Run one chunk's episodes through :func:`navgame.game.rollout.rollout` (one batch) and return its CSV
    rows (``EPISODE_COLUMNS``, no header)."""
    sc = scenarios.make(ch.scenario, speed_ratio=ch.speed_ratio, **ch.overrides)
    episodes = np.arange(ch.start, ch.stop, dtype=np.int64)
    seeds = ch.seed * SEED_STRIDE + episodes
    ep = rollout(sc, _controller(ch.controller), _adversary(ch.adversary), seeds)
    cell = [ch.controller, ch.adversary, ch.scenario, fmt_float(ch.speed_ratio)]
    rows = []
    for b in range(len(seeds)):
        oc = int(ep.outcome[b])
        ttc = fmt_float(ep.t[b]) if oc == CAPTURE else "nan"
        ends = [fmt_float(ep.min_clearance[b]), fmt_float(ep.phi[b])]
        rows.append([*cell, int(episodes[b]), int(seeds[b]), OUTCOME_NAMES[oc], int(ep.steps[b]), ttc, *ends])
    return csv_text(None, rows)


def _prepare_dir(cfg: BenchConfig, out: Path, force: bool) -> None:
    """Create DIR, or check that it belongs to the same config (``force``: start it afresh).

    ``config.json`` also records :func:`code_digest` from when DIR was started; resuming after the
    simulator's code changed is allowed (the fingerprint cannot tell a bug fix from a refactoring) but warned
    about, since finished chunks are reused as they are.
    """
    out.mkdir(parents=True, exist_ok=True)
    cfile = out / "config.json"
    fp = cfg.fingerprint()
    code = code_digest()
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
            for name in OUTPUT_FILES:
                (out / name).unlink(missing_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    for tmp in (out / "chunks").glob(".*.tmp"):  # left by a writer killed mid-write; never a finished chunk
        tmp.unlink(missing_ok=True)
    atomic_write(
        cfile,
        json.dumps({"fingerprint": fp, "code": code, "config": cfg.to_dict()}, indent=2, sort_keys=True),
    )


def _assemble(chunks: list[Chunk], chunk_dir: Path) -> str:
    """The rows of every chunk file, in canonical order (checked for completeness)."""
    parts = []
    for ch in chunks:
        text = (chunk_dir / ch.file).read_text()
        if text.count("\n") != ch.stop - ch.start:
            raise RuntimeError(
                f"chunk {ch.file} has {text.count(chr(10))} rows, expected {ch.stop - ch.start}; "
                "delete it and run again"
            )
        parts.append(text)
    return "".join(parts)


def _meta(cfg: BenchConfig, history: list[dict[str, Any]], this: dict[str, Any]) -> dict[str, Any]:
    """``meta.json``: the run's provenance, seeds and speed over every invocation (``this`` the latest)."""
    history = [*history, this]
    ran = [h for h in history if h.get("episodes_run")]
    tot_run = sum(h["episodes_run"] for h in ran)
    tot_sim = sum(h["sim_wall_s"] for h in ran)
    return {
        "name": cfg.name,
        "description": cfg.description,
        "benchmark_version": BENCHMARK_VERSION,
        "fingerprint": cfg.fingerprint(),
        "code": code_digest(),
        "versions": versions(),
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


def _history(meta_path: Path) -> list[dict[str, Any]]:
    """The invocations recorded in an existing ``meta.json`` (none if it is missing or unreadable)."""
    if not meta_path.exists():
        return []
    try:
        return list(json.loads(meta_path.read_text()).get("invocations", []))
    except (json.JSONDecodeError, AttributeError, TypeError):
        return []


def run_sweep(
    cfg: BenchConfig,
    out: str | os.PathLike[str],
    *,
    jobs: int | None = None,
    force: bool = False,
    progress: bool = True,
    after_chunk: Callable[[int], None] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Run (or resume) the sweep ``cfg`` into ``out``: chunks, the three CSVs, ``config.json`` and
    ``meta.json`` (the plots and ``report.md`` are drawn from those by the command); returns the meta data.

    ``jobs`` worker processes (default ``os.cpu_count()``; 1 runs in this process). ``after_chunk(n)`` is
    called after the n-th chunk finished in this invocation (tests use it to interrupt a sweep).
    ``backend="ray"`` runs the chunks as Ray tasks (:mod:`navgame.bench.executors`) on the cluster at
    ``address`` (default: a local Ray with ``jobs`` CPUs); the driver writes the chunk files with either
    backend, so the tables are the same, row for row.
    """
    executor = make_executor(backend, jobs, address)  # fails before any work (e.g. Ray not installed)
    t_start = time.time()
    outp = Path(out)
    validate(cfg)
    _prepare_dir(cfg, outp, force)
    chunk_dir = outp / "chunks"
    all_chunks = chunks_of(cfg)
    done = {p.name for p in chunk_dir.glob("*.csv")}
    todo = [c for c in all_chunks if c.file not in done]
    ep_todo = sum(c.stop - c.start for c in todo)
    bar = tqdm(
        total=cfg.total_episodes,
        initial=cfg.total_episodes - ep_todo,
        unit="ep",
        desc=f"bench {cfg.name}",
        disable=not progress,
        dynamic_ncols=True,
        mininterval=0.5,
        smoothing=0.05,
    )
    finished = 0

    def on_result(i: int, text: str) -> None:
        nonlocal finished
        ch = todo[i]
        atomic_write(chunk_dir / ch.file, text)
        bar.update(ch.stop - ch.start)
        finished += 1
        if after_chunk is not None:
            after_chunk(finished)

    t_sim = time.time()
    try:
        if todo:
            executor.map(simulate_chunk, todo, on_result)
    finally:
        bar.close()
    sim_wall = time.time() - t_sim
    body = _assemble(all_chunks, chunk_dir)
    atomic_write(outp / "episodes.csv", csv_text(EPISODE_COLUMNS, []) + body)
    summary, thresholds = compute_tables(cfg, parse_rows(body))
    atomic_write(outp / "summary.csv", csv_text(SUMMARY_COLUMNS, summary))
    atomic_write(outp / "thresholds.csv", csv_text(THRESHOLD_COLUMNS, thresholds))
    meta_path = outp / "meta.json"
    this = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t_start)),
        "wall_s": round(time.time() - t_start, 3),
        "sim_wall_s": round(sim_wall, 3),
        "jobs": max(1, min(executor.jobs, len(todo))),
        "backend": executor.label,
        "episodes_run": ep_todo,
        "episodes_reused": cfg.total_episodes - ep_todo,
        "episodes_per_s": round(ep_todo / sim_wall, 2) if ep_todo and sim_wall > 0 else None,
        "command": " ".join(sys.argv),
    }
    meta = _meta(cfg, _history(meta_path), this)
    atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
    return meta
