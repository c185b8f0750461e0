"""One training run per seed (``--seeds 0-7``), one after another here or as Ray tasks.

Each seed's run lives in ``OUT/seed-S`` with its own checkpoints and logs; a finished run
(``OUT/seed-S/model.zip``) is skipped and an interrupted one resumes, so rerunning the command completes a set.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["parse_seeds", "run_seeds"]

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


def run_seeds(
    train_one: Callable[[dict[str, Any], str, str], str],
    seeds: Sequence[int],
    tasks: Sequence[SeedTask],
    backend: str = "local",
    address: str | None = None,
    jobs: int | None = None,
) -> dict[int, str]:
    """Run ``train_one(*task)`` for each seed's task, here in turn (``local``) or as Ray tasks (``ray``);
    ``train_one`` is a module-level function (Ray pickles it by name) that returns the model's path.
    Returns seed -> model path."""
    done: dict[int, str] = {}
    if backend == "ray":
        from navgame.bench import ray_backend

        ray_backend.map_unordered(
            train_one, list(tasks), address=address, num_cpus=jobs,
            on_result=lambda i, path: done.__setitem__(seeds[i], path),
        )  # fmt: skip
    else:
        for sd, task in zip(seeds, tasks, strict=True):
            done[sd] = train_one(*task)
            print(f"seed {sd}: {done[sd]}")
    return done
