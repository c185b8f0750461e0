"""One training run per seed (``--seeds 0-7``): one after another here, ``--jobs N`` at a time in worker
processes here, or as Ray tasks.

Each seed's run lives in ``OUT/seed-S`` with its own checkpoints and logs; a finished run
(``OUT/seed-S/model.zip``) is skipped and an interrupted one resumes, so rerunning the command completes a set.
:func:`seed_table` ends the set with each seed's final capture rate (95 % Wilson interval) and the mean and
spread (standard deviation, min-max) across seeds.
"""

from __future__ import annotations

import argparse
import multiprocessing
import statistics
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from navgame.bench import ray_backend
from navgame.bench.files import check_writable
from navgame.bench.stats import wilson_interval
from training.config import ConfigError, PPOConfig, settings_differ
from training.runs import says_how_to_resume

__all__ = ["parse_seeds", "check_run_args", "run_seeds", "run_seed_set", "check_same_settings", "seed_table"]

SeedTask = tuple[dict[str, Any], str, str]
"""What one seed's run needs: the config as a dict, its ``--out`` and its command line."""


def parse_seeds(spec: str) -> list[int]:
    """``"0-7"`` -> 0..7, ``"0,3,5"`` -> [0, 3, 5], ``"2-4,9"`` -> [2, 3, 4, 9]."""
    seeds: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            seeds.extend(range(int(lo), int(hi) + 1) if dash else [int(lo)])
        except ValueError:
            raise ValueError(f"bad --seeds {spec!r}: write e.g. 0-7 or 0,3,5") from None
    if not seeds or any(x < 0 for x in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"bad --seeds {spec!r}: non-negative, distinct seeds, e.g. 0-7")
    return seeds


def check_run_args(args: argparse.Namespace) -> list[int] | None:
    """A trainer's ``--seeds`` (``None``: one run), after checking it against ``--resume`` and ``--backend``
    and that ``--out`` is writable (nothing is created): all before any work."""

    seeds = parse_seeds(args.seeds) if getattr(args, "seeds", None) else None
    if seeds and args.resume:
        raise ValueError("--seeds resumes interrupted runs by itself; drop --resume")
    jobs = getattr(args, "jobs", None)
    if jobs is not None and jobs < 1:
        raise ValueError(f"--jobs must be at least 1, got {jobs}")
    if not seeds and getattr(args, "backend", "local") == "ray":
        raise ValueError("--backend ray runs several seeds: add --seeds, e.g. --seeds 0-7")
    check_writable(Path(args.out))
    return seeds


def run_seeds(
    train_one: Callable[[dict[str, Any], str, str], str],
    seeds: Sequence[int],
    tasks: Sequence[SeedTask],
    backend: str = "local",
    address: str | None = None,
    jobs: int | None = None,
) -> dict[int, str]:
    """Run ``train_one(*task)`` for each seed's task, here (``local``: in turn, or ``jobs`` at a time in
    worker processes) or as Ray tasks (``ray``, ``jobs`` CPUs of a local Ray);
    ``train_one`` is a module-level function or a method of a module-level object (Ray and the worker
    processes pickle it by name) that returns the model's path.
    Returns seed -> model path."""
    done: dict[int, str] = {}
    if backend == "ray":
        ray_backend.map_unordered(
            train_one,
            list(tasks),
            address=address,
            num_cpus=jobs,
            on_result=lambda i, path: done.__setitem__(seeds[i], path),
        )
    elif jobs is not None and jobs > 1 and len(tasks) > 1:
        # fresh interpreters (spawn): torch and numba are not fork-safe once used. The workers share the
        # terminal's process group, so a Ctrl-C reaches each one's learn loop, which keeps a checkpoint
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx) as pool:
            futures = {pool.submit(train_one, *task): sd for sd, task in zip(seeds, tasks, strict=True)}
            for fut in as_completed(futures):
                done[futures[fut]] = fut.result()
                print(f"seed {futures[fut]}: {done[futures[fut]]}")
        done = {sd: done[sd] for sd in seeds}
    else:
        for sd, task in zip(seeds, tasks, strict=True):
            done[sd] = train_one(*task)
            print(f"seed {sd}: {done[sd]}")
    return done


def run_seed_set(
    train_one: Callable[[dict[str, Any], str, str], str],
    cfg: PPOConfig,
    args: argparse.Namespace,
    seeds: Sequence[int],
    command_line: Callable[[argparse.Namespace], str],
    free: tuple[str, ...] = (),
) -> dict[int, str]:
    """A trainer's ``--seeds``: one task per seed (``cfg`` with that seed, ``OUT/seed-S``, its command line
    from ``command_line``) run by :func:`run_seeds` with ``args``' backend; seed -> model path. A seed run
    already in ``OUT`` (finished, or interrupted and so resumed) must have been started with the same
    settings (beyond ``RESUME_FREE`` and ``free``), else a :class:`~training.config.ConfigError` naming them,
    before any work, unless ``args.override``."""
    tasks = []
    for sd in seeds:
        sub = argparse.Namespace(**{**vars(args), "out": str(Path(args.out) / f"seed-{sd}"), "seed": sd})
        mine = cfg.replace(seed=sd)
        if not getattr(args, "override", False):
            check_same_settings(mine, Path(sub.out), free)
        tasks.append((mine.to_dict(), sub.out, command_line(sub)))
    Path(args.out).mkdir(parents=True, exist_ok=True)
    with says_how_to_resume("run the same command again to resume the set"):
        return run_seeds(train_one, seeds, tasks, args.backend, args.address, args.jobs)


def check_same_settings(cfg: PPOConfig, out: Path, free: tuple[str, ...] = ()) -> None:
    """A :class:`~training.config.ConfigError` if the run in ``out`` (its ``config.json``) was started with
    other settings than ``cfg`` (beyond ``RESUME_FREE`` and ``free``); nothing if there is none yet."""
    saved = out / "config.json"
    if not saved.exists():
        return
    differs = settings_differ(type(cfg).from_json(saved), cfg, skip=(*cfg.RESUME_FREE, *free))
    if differs:
        raise ConfigError(
            f"--seeds: the run in {str(out)!r} was started with {differs}; give the settings it was started "
            "with (its config.json), another --out, or --override to apply them to the unfinished runs "
            "(recorded in their history)"
        )


def seed_table(counts: Mapping[int, tuple[int, int]], what: str = "capture rate") -> list[str]:
    """Lines of a table across seeds from seed -> (captures, episodes) of each run's final evaluation: per
    seed the rate with its 95 % Wilson interval, then the mean, the standard deviation and the min-max of the
    rates across seeds (seeds without episodes are listed as such and left out of the summary)."""

    lines = [f"{'seed':>6}  {what:>12}  {'95% interval':>16}  episodes"]
    rates = []
    for sd, (k, n) in sorted(counts.items()):
        if n <= 0:
            lines.append(f"{sd:>6}  {'-':>12}  {'-':>16}  0 (not evaluated)")
            continue
        lo, hi = wilson_interval(k, n)
        rates.append(k / n)
        lines.append(f"{sd:>6}  {k / n:>12.3f}  [{float(lo):.3f}, {float(hi):.3f}]  {n}")
    if rates:
        sd_ = statistics.stdev(rates) if len(rates) > 1 else 0.0
        lines.append(
            f"{len(rates)} seeds: mean {statistics.fmean(rates):.3f}, std {sd_:.3f}, "
            f"min-max {min(rates):.3f}-{max(rates):.3f}"
        )
    return lines


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """The arguments every trainer shares: ``--resume`` / ``--override``, progress, verbosity, ``--seeds`` and
    where they run."""
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument(
        "--override",
        action="store_true",
        help="with --resume: apply flags or --config values that differ "
        "from the run's config (recorded in its history); without it such a resume is refused",
    )
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (shown when stderr is a terminal)"
    )
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (1 prints the training tables)")
    p.add_argument(
        "--seeds",
        default=None,
        metavar="SPEC",
        help="train one run per seed, e.g. 0-7 or 0,3,5; each run in OUT/seed-S with its own checkpoints and "
        "logs; finished runs (OUT/seed-S/model.zip) are skipped, interrupted ones resume; ends with a table "
        "across seeds",
    )
    p.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="run --seeds here (local: one after another, or --jobs at a time) or as Ray tasks (ray; "
        "pip install -e '.[ray]')",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="seeds trained at once (local: worker processes, default 1; ray: the local Ray's CPUs, default "
        "all cores)",
    )
