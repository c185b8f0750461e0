"""``navgame bench``: the capture-failure sweep, resumable, deterministic, in parallel over the cores.

A sweep runs every *cell* (controller x adversary x scenario x speed ratio) for ``episodes`` episodes. Episode
``e`` of every cell starts from the scenario's seeded random valid start with seed ``seed * 1_000_000 + e``,
so cells of one scenario share their starts across adversaries, controllers and ratios (paired
comparisons). Each world's outcome depends only on its seed and its speed cap, never on the batch it runs in.

Speed ratio rule: the robot's speed cap is fixed and the obstacles' cap is ``v_robot_max / ratio``; the horizon
is the same at every ratio (``meta.json``'s ``horizon_rule`` gives it in seconds and in multiples of the
longest unobstructed crossing ``2 rho0 / v_robot_max``), so a timeout means the robot was blocked.

Modes (config key ``mode``):

* ``grid`` (default): every start at every ratio of ``speed_ratios``; chunks are (cell, episode range);
* ``critical``: every start's critical ratio (the ratio above which it is captured) by batched bisection in
  log ratio (:mod:`navgame.bench.critical`), after a probe grid of ``[critical] probes`` ratios that every start
  runs first. Chunks are ((controller, adversary, scenario), range of starts); each runs its starts' whole
  bisection in one worker, one simulator batch per round with every world at its own ratio
  (:mod:`navgame.bench.chunks`). The probe episodes are ``episodes.csv`` (the grid tables and the logistic fit
  come with them, on the probe ratios: the same rows a grid sweep on those ratios writes), the per-start
  results ``critical.csv``.

==========================  ===============================================================================
command                     what it does
==========================  ===============================================================================
``navgame bench --quick``   the quick suite (packaged ``quick``): every adversary, 6 ratios, a few minutes
                            on 2 cores; writes ``runs/bench-quick``
``navgame bench``           the full default suite (packaged ``default``); writes ``runs/bench``
``--config FILE``           a TOML grid (:mod:`navgame.bench.config`); output ``runs/bench-NAME`` by default
``--config NAME``           a packaged suite: ``quick``, ``default``, ``baselines``, ``k_sweep``
``--out DIR``               output directory
``--jobs N``                worker processes (default: all cores)
``--seed S``                base seed (overrides the config's ``seed``)
``--force``                 discard DIR's chunks and results first
==========================  ===============================================================================

The config keys and the packaged suites: :mod:`navgame.bench.config`.

Output files in DIR
-------------------

``robust.csv`` — the robust threshold: per (controller, scenario) the largest threshold over every adversary;
columns in :mod:`navgame.bench.robust`. ``report.md`` leads with it and ``navgame bench`` prints it last.

``seeds.csv`` — where the suite lists several training seeds of a learned robot or adversary (specs that differ
only in ``seed-N``): per variant the interquartile mean across seeds and its bootstrap interval of the capture
rate, the collision rate and the (robust) threshold; columns in :mod:`navgame.bench.seeds`.

``episodes.csv`` — one row per episode, in canonical order (config order of controller, adversary, scenario,
ratio, then episode; critical mode: the probe-grid episodes):

==================  =======================================================================================
column              meaning
==================  =======================================================================================
controller          controller spec as written in the config (``[placeholders]`` substituted)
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

``critical.csv`` — critical mode: one row per start of every (controller, adversary, scenario), by episode:

==================  =======================================================================================
column              meaning
==================  =======================================================================================
controller          controller spec, adversary spec, scenario name (as in ``episodes.csv``)
adversary, scenario
episode, seed       the start (as in ``episodes.csv``)
status              ``RESOLVED`` (``lower <= r* < upper``, ``upper / lower <= 1 + rtol``), ``ALWAYS``
                    (captured at ``ratio_min``: left-censored, ``lower = 0``), ``NEVER`` (not captured at
                    ``ratio_max``: right-censored, ``upper = inf``), ``NONMONOTONE`` (captured at or below a
                    ratio where it failed; the bracket is the ratio above which every evaluation captured)
lower, upper        the bracket of the critical ratio: the largest ratio run where it failed, the smallest
                    ratio above that where it was captured
estimate            ``sqrt(lower * upper)``; NaN when censored
evaluations         episodes this start ran (probe grid and bisection rounds)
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

``blocks.csv`` (grid mode) — per (controller, scenario, speed_ratio, adversary) the starts it blocks, those only
it blocks, and the union over the suite (:mod:`navgame.bench.blocks`).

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
failures            episodes not captured (collisions + timeouts), over every ratio
collision_share     collisions / failures (NaN without failures)
timeout_share       timeouts / failures
failures_below      the same three at the ratios below the threshold (critical mode: the median critical
                    ratio; grid mode: the fitted threshold; every ratio when it is never reached, none when
                    it is always reached): ``failures_below``, ``collision_share_below``,
                    ``timeout_share_below``
starts              critical mode only (empty in grid mode, like the fields below): starts of the cell
n_always, n_never   left-censored (captured at ``ratio_min``) and right-censored (not at ``ratio_max``) starts
n_nonmonotone       non-monotone starts (see ``critical.csv``; the capture curve resolves them on the grid)
critical_status     status of the median critical ratio: ``crossed``, ``always captures``, ``never captures``
critical_median     median critical ratio (:func:`navgame.bench.critical_stats.median_threshold`); NaN unless
                    crossed
critical_lo,        distribution-free order-statistic 95 % interval of the median, widened to the brackets
critical_hi         (``0`` / ``inf`` beyond the range)
dkw_eps             half-width of the simultaneous 95 % DKW band of the capture curve, ``sqrt(log(40) / 2N)``
intervals_agree     whether the median's interval overlaps the grid fit's on the probes (``True`` / ``False``;
                    empty when the fit has no interval, ``bootstrap = 0``)
critical_episodes   episodes the cell's bisection ran (probe grid included)
==================  =======================================================================================

the plots, each a PNG with a PDF beside it (:mod:`navgame.viz.bench_plots`): ``capture_vs_ratio``,
``collision_vs_ratio`` (a panel per scenario and controller, at most 4 columns; one line per adversary in its
fixed colour with its Wilson interval; thresholds as ticks on the 50 % line with their interval),
``failure_shares`` (collision and timeout rates stacked, pooled over the adversaries), ``crossplay`` (capture
rate, robots x adversaries, at ratios 2 and 4), ``robust_threshold`` (each robot's robust threshold and its
adversary, a panel per scenario), ``threshold_vs_k`` (robust threshold and collision rate vs k, drawn when the
sweep has >= 3 navfn controllers differing only in k); ``report.md``, ``meta.json``
(versions, ``benchmark_version``, code digest, config, ``mode``, ``horizon_rule``, seeds; each invocation's
commit, times, episodes simulated and episodes/s, interrupted ones included, and their ``totals``: keys in
:mod:`navgame.bench.meta`; in critical mode ``episodes_run`` counts the bisection's episodes too), ``config.json`` (the config and its fingerprint), ``chunks/`` (one CSV per finished
grid chunk; a ``.starts`` and a ``.csv`` file per critical chunk, the ``.csv`` written last).
:func:`run_sweep` writes the CSVs and the JSON files; the command then draws the PNGs
(:mod:`navgame.viz.bench_plots`) and writes ``report.md`` (:mod:`navgame.bench.report`), as ``navgame plot
DIR`` does again from the CSVs.

One sweep at a time: :func:`run_sweep` holds an exclusive lock on DIR (``DIR/.navgame.lock``,
:func:`navgame.bench.files.lock_dir`); a second sweep into DIR fails at once naming the process that has it.
The lock goes with its process, however it ends, so a killed sweep never blocks the next one.

Resuming: work is split into chunks (cell x range of episodes; critical mode: (controller, adversary,
scenario) x range of starts), each written atomically when finished and named by a digest of what decides
its episodes (:func:`navgame.bench.chunks.chunk_key`: the cell, the seeds, the source of the simulator and
policies, the model and plug-in files its specs name). Running the same command again skips finished
chunks and produces the same tables; ``episodes.csv`` is byte-identical whatever ``--jobs`` is or how often
the sweep was interrupted (even by SIGKILL); in critical mode so is ``critical.csv``, whatever the chunking
too. A reordered or extended config in the same DIR reuses every chunk it shares; a change of the code that
decides episodes, or of a model file, recomputes the chunks it decides (the sweep says how many it reused).
``--force`` discards every chunk.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tqdm import tqdm

from navgame.bench.blocks import BLOCK_COLUMNS, block_rows
from navgame.bench.chunks import Chunk, CritChunk, chunks_of, run_chunk, simulate_chunk
from navgame.bench.config import BenchConfig, validate
from navgame.bench.executors import Executor, make_executor
from navgame.bench.files import atomic_write, lock_dir
from navgame.bench.meta import history, horizon_rule, meta
from navgame.bench.robust import ROBUST_COLUMNS, robust_rows
from navgame.bench.seeds import SEED_COLUMNS, seed_rows
from navgame.bench.tables import (
    CRITICAL_COLUMNS,
    EPISODE_COLUMNS,
    SUMMARY_COLUMNS,
    THRESHOLD_COLUMNS,
    compute_tables,
    csv_text,
    parse_rows,
)
from navgame.provenance import code_digest, git_changes, git_commit

__all__ = ["OUTPUT_FILES", "Chunk", "CritChunk", "chunks_of", "simulate_chunk", "horizon_rule", "run_sweep"]

OUTPUT_FILES = (
    "episodes.csv",
    "critical.csv",
    "summary.csv",
    "thresholds.csv",
    "robust.csv",
    "seeds.csv",
    "blocks.csv",
    "meta.json",
    "report.md",
    "capture_vs_ratio.png",
    "collision_vs_ratio.png",
    "failure_shares.png",
    "threshold_vs_k.png",
    "threshold_vs_k.pdf",
)
"""The files of DIR besides ``config.json`` and ``chunks/`` (``--force`` deletes them)."""


def _prepare_dir(cfg: BenchConfig, out: Path, force: bool) -> None:
    """Create DIR (``force``: discard its chunks and results first) and record the config in ``config.json``.

    Chunks are content-addressed (:func:`navgame.bench.chunks.chunk_key`), so a DIR that held another config
    keeps its chunks: those of cells this config shares are reused, the others are left unused. Its old
    results and ``meta.json`` (whose totals are per config) are removed then, with a note.
    """
    out.mkdir(parents=True, exist_ok=True)
    cfile = out / "config.json"
    fp = cfg.fingerprint()
    if force:
        shutil.rmtree(out / "chunks", ignore_errors=True)
    old_fp = None
    if cfile.exists():
        try:
            old_fp = json.loads(cfile.read_text()).get("fingerprint")
        except (json.JSONDecodeError, AttributeError):
            old_fp = None
    if force or (old_fp is not None and old_fp != fp):
        if old_fp is not None and old_fp != fp and not force:
            print(
                f"navgame bench: {str(out)!r} held another config (fingerprint {old_fp} -> {fp}): its finished "
                "chunks of the cells both share are reused (chunks are named by what decides their episodes); "
                "its results and meta.json are replaced",
                file=sys.stderr,
            )
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
    (out / "chunks").mkdir(exist_ok=True)
    for tmp in (out / "chunks").glob(".*.tmp"):  # left by a writer killed mid-write; never a finished chunk
        tmp.unlink(missing_ok=True)
    atomic_write(
        cfile,
        json.dumps(
            {"fingerprint": fp, "code": code_digest(), "config": cfg.to_dict()}, indent=2, sort_keys=True
        ),
    )


def _read_chunk(chunk_dir: Path, ch: Chunk | CritChunk) -> list[str]:
    """The texts of a finished chunk's files (checked for their row counts)."""
    texts = []
    for name, expected in zip(ch.files, ch.rows):
        text = (chunk_dir / name).read_text()
        if text.count("\n") != expected:
            raise RuntimeError(
                f"chunk {name} has {text.count(chr(10))} rows, expected {expected}; delete it and run again"
            )
        texts.append(text)
    return texts


def _assemble(cfg: BenchConfig, chunks: list[Chunk] | list[CritChunk], chunk_dir: Path) -> tuple[str, str]:
    """The episode rows and (critical mode) the per-start rows of every chunk, in canonical order.

    Grid chunks are concatenated; a critical chunk holds every probe ratio of a range of starts, so each
    (controller, adversary, scenario)'s episode rows are sorted by ratio, then episode (the grid order).
    """
    if cfg.mode != "critical":
        return "".join(_read_chunk(chunk_dir, ch)[0] for ch in chunks), ""
    starts: list[str] = []
    episodes: list[str] = []
    by_group: dict[tuple[int, ...], list[list[str]]] = {}
    for ch in chunks:
        assert isinstance(ch, CritChunk)
        crit, eps = _read_chunk(chunk_dir, ch)
        starts.append(crit)
        by_group.setdefault(ch.group, []).extend(parse_rows(eps))
    col = {c: i for i, c in enumerate(EPISODE_COLUMNS)}
    for rows in by_group.values():
        rows.sort(key=lambda r: (float(r[col["speed_ratio"]]), int(r[col["episode"]])))
        episodes.append(csv_text(None, rows))
    return "".join(episodes), "".join(starts)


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
    with lock_dir(outp):  # a second sweep into DIR fails here, at once (navgame.bench.files.lock_dir)
        return _sweep(cfg, outp, executor, t_start, force, progress, after_chunk)


def _sweep(
    cfg: BenchConfig,
    outp: Path,
    executor: Executor,
    t_start: float,
    force: bool,
    progress: bool,
    after_chunk: Callable[[int], None] | None,
) -> dict[str, Any]:
    """:func:`run_sweep` once DIR's lock is held."""
    changes = git_changes(exclude=outp)  # the checkout as the sweep starts (edits during it do not count)
    _prepare_dir(cfg, outp, force)
    chunk_dir = outp / "chunks"
    all_chunks = chunks_of(cfg)
    done = {p.name for p in chunk_dir.glob("*") if p.is_file()}
    todo = [c for c in all_chunks if not set(c.files) <= done]
    reused = len(all_chunks) - len(todo)
    mine = {f for c in all_chunks for f in c.files}
    unused = len({f for f in done if not f.startswith(".")} - mine)
    if reused or unused:
        print(
            f"navgame bench: {reused} of {len(all_chunks)} chunks already in {str(chunk_dir)!r} (same cell, "
            f"seeds, code and models): reused; {len(todo)} to run"
            + (
                f"; {unused} other chunk files there (another config, or older code) are not used"
                if unused
                else ""
            ),
            file=sys.stderr,
        )
    size = {id(c): c.rows[-1] for c in all_chunks}  # episodes.csv rows of a chunk (the progress unit)
    ep_todo = sum(size[id(c)] for c in todo)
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
    simulated = 0
    evals = CRITICAL_COLUMNS.index("evaluations")

    def on_result(i: int, texts: tuple[str, ...]) -> None:
        nonlocal finished, simulated
        ch = todo[i]
        for name, text in zip(ch.files, texts):  # the last file marks the chunk finished
            atomic_write(chunk_dir / name, text)
        if isinstance(ch, CritChunk):
            simulated += sum(int(r[evals]) for r in parse_rows(texts[0]))
        else:
            simulated += ch.stop - ch.start
        bar.update(size[id(ch)])
        finished += 1
        if after_chunk is not None:
            after_chunk(finished)

    meta_path = outp / "meta.json"

    def record(interrupted: bool) -> dict[str, Any]:
        """This invocation's record in ``meta.json`` (:mod:`navgame.bench.meta`)."""
        sim_wall = time.time() - t_sim
        return {
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(t_start)),
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "commit": git_commit(),
            "uncommitted": changes,
            "code": code_digest(),
            "wall_s": round(time.time() - t_start, 3),
            "sim_wall_s": round(sim_wall, 3),
            "jobs": max(1, min(executor.jobs, len(todo))),
            "backend": executor.label,
            "episodes_run": simulated,
            "episodes_reused": cfg.total_episodes - ep_todo,
            "episodes_per_s": round(simulated / sim_wall, 2) if simulated and sim_wall > 0 else None,
            "command": " ".join(sys.argv),
            "interrupted": interrupted,
        }

    t_sim = time.time()
    try:
        if todo:
            executor.map(run_chunk, todo, on_result)
    except BaseException:  # interrupted (Ctrl-C, a worker's error): its finished chunks count in meta.json
        atomic_write(meta_path, json.dumps(meta(cfg, history(meta_path), record(True)), indent=2) + "\n")
        raise
    finally:
        bar.close()
    this = record(False)
    body, starts = _assemble(cfg, all_chunks, chunk_dir)
    atomic_write(outp / "episodes.csv", csv_text(EPISODE_COLUMNS, []) + body)
    crit_rows = None
    if cfg.mode == "critical":
        atomic_write(outp / "critical.csv", csv_text(CRITICAL_COLUMNS, []) + starts)
        crit_rows = parse_rows(starts)
    episodes = parse_rows(body)
    summary, thresholds = compute_tables(cfg, episodes, crit_rows)
    atomic_write(outp / "summary.csv", csv_text(SUMMARY_COLUMNS, summary))
    if cfg.mode == "grid":  # the starts each adversary blocks, and the union (every adversary plays them all)
        ep_dicts = [dict(zip(EPISODE_COLUMNS, r)) for r in episodes]
        atomic_write(outp / "blocks.csv", csv_text(BLOCK_COLUMNS, block_rows(ep_dicts)))
    atomic_write(outp / "thresholds.csv", csv_text(THRESHOLD_COLUMNS, thresholds))
    th_dicts = [dict(zip(THRESHOLD_COLUMNS, t)) for t in thresholds]
    robust = robust_rows(th_dicts)
    atomic_write(
        outp / "robust.csv", csv_text(ROBUST_COLUMNS, [[r[c] for c in ROBUST_COLUMNS] for r in robust])
    )
    across = seed_rows([dict(zip(SUMMARY_COLUMNS, r)) for r in summary], th_dicts, robust)
    if across:
        atomic_write(
            outp / "seeds.csv", csv_text(SEED_COLUMNS, [[r[c] for c in SEED_COLUMNS] for r in across])
        )
    this["wall_s"] = round(time.time() - t_start, 3)  # the tables' time included
    out = meta(cfg, history(meta_path), this)
    atomic_write(meta_path, json.dumps(out, indent=2) + "\n")
    return out
