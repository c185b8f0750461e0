"""The SB3 callbacks of both trainers: checkpoints at rollout boundaries, periodic evaluation, the training
episodes' outcome rates, a progress bar.

This module imports Stable-Baselines3 (slow): the trainers import it when they train, so that
``navgame --help`` does not pay for it.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from tqdm.auto import tqdm

from training.evaluate import EvalResult
from training.runs import CHECKPOINT_PREFIX

__all__ = ["RolloutCheckpoint", "PeriodicEval", "OutcomeLogger", "TqdmProgress", "EVAL_CSV_HEADER"]

EVAL_CSV_HEADER = [
    "timesteps",
    "wall_s",
    "episodes",
    "capture_rate",
    "capture_lo",
    "capture_hi",
    "collision_rate",
    "collision_lo",
    "collision_hi",
    "timeout_rate",
    "mean_steps",
]
"""The columns of a run's ``eval.csv`` (:class:`PeriodicEval`)."""


class RolloutCheckpoint(CheckpointCallback):
    """``CheckpointCallback`` that saves at rollout boundaries (after the update) every ``every``
    timesteps, so a resumed run restarts exactly where a finished rollout left off; :meth:`boundary` is the
    boundary to save at when training stops in between."""

    def __init__(self, every: int, save_path: str | Path, save_vecnormalize: bool) -> None:
        super().__init__(1, str(save_path), CHECKPOINT_PREFIX, save_vecnormalize=save_vecnormalize)
        self.every = int(every)
        self.last = -1
        self.rollout_start = -1
        self.collecting = False

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.last < 0:
            self.last = self.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.num_timesteps - self.last >= self.every:
            self.save_now()
        self.rollout_start = int(self.model.num_timesteps)
        self.collecting = True

    def _on_rollout_end(self) -> None:
        self.collecting = False

    def boundary(self, default: int) -> int:
        """The timestep count the model has learned from: during a rollout, the count it started at (the
        rollout's steps are dropped); otherwise the model's count (``default`` before any rollout)."""
        if self.collecting and self.rollout_start >= 0:
            return self.rollout_start
        return int(self.model.num_timesteps) if self.model is not None else int(default)

    def save_now(self) -> Path:
        """Save the model (and its VecNormalize statistics) at its current timestep count."""
        self.num_timesteps = self.last = int(self.model.num_timesteps)
        Path(self.save_path).mkdir(parents=True, exist_ok=True)
        path = self._checkpoint_path(extension="zip")
        self.model.save(path)
        venv = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and venv is not None:
            venv.save(self._checkpoint_path("vecnormalize_", extension="pkl"))
        return Path(path)


class PeriodicEval(BaseCallback):
    """Evaluates the model every ``every`` timesteps (0: only when :meth:`evaluate_now` is called) with
    ``evaluate(model) -> EvalResult``; logs ``eval/*``, appends a row to ``csv_path`` and keeps the model with
    the lowest capture rate as ``best_model.zip`` beside it (for an adversary: the strongest so far; the
    deterministic policy's strength is not monotone in training time)."""

    def __init__(self, evaluate: Callable[[Any], EvalResult], every: int, csv_path: Path) -> None:
        super().__init__()
        self.evaluate = evaluate
        self.every = int(every)
        self.csv_path = csv_path
        self.last = -1
        self.t0 = time.time()
        self.results: list[tuple[int, EvalResult]] = []
        self.best = self._best_so_far()

    def _best_so_far(self) -> float:
        """The lowest capture rate in an existing ``eval.csv`` (a resumed run keeps its best model)."""
        if not self.csv_path.exists() or not (self.csv_path.parent / "best_model.zip").exists():
            return math.inf
        try:
            with self.csv_path.open() as f:
                return min((float(r["capture_rate"]) for r in csv.DictReader(f)), default=math.inf)
        except (OSError, ValueError, KeyError):
            return math.inf

    def _init_callback(self) -> None:
        if self.last < 0:
            self.last = self.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        if self.every and self.num_timesteps - self.last >= self.every:
            self.evaluate_now()

    def evaluate_now(self, model: Any = None) -> EvalResult:
        """Evaluate ``model`` (default: the one being trained) at its timestep count; returns the result."""
        if model is not None:
            self.model = model
        self.num_timesteps = self.last = int(self.model.num_timesteps)
        res = self.evaluate(self.model)
        self.results.append((self.num_timesteps, res))
        lo, hi = res.capture_ci
        clo, chi = res.collision_ci
        if getattr(self.model, "_logger", None) is not None:  # not when evaluated before any learn() call
            for key, value in (
                ("capture_rate", res.capture_rate),
                ("capture_ci_lo", lo),
                ("capture_ci_hi", hi),
                ("collision_rate", res.collision_rate),
                ("timeout_rate", res.timeout_rate),
                ("mean_steps", res.mean_steps),
            ):
                self.logger.record(f"eval/{key}", value)
        if res.capture_rate < self.best:
            self.best = res.capture_rate
            self.model.save(str(self.csv_path.parent / "best_model.zip"))
        new = not self.csv_path.exists()
        with self.csv_path.open("a", newline="") as f:
            w = csv.writer(f)
            if new:
                w.writerow(EVAL_CSV_HEADER)
            w.writerow(
                [
                    self.num_timesteps,
                    round(time.time() - self.t0, 2),
                    res.episodes,
                    res.capture_rate,
                    lo,
                    hi,
                    res.collision_rate,
                    clo,
                    chi,
                    res.timeout_rate,
                    res.mean_steps,
                ]
            )
        return res


class OutcomeLogger(BaseCallback):
    """Logs the training episodes' capture and collision rates per rollout (``rollout/*``) from the
    ``is_capture`` / ``is_collision`` infos of navgame's VecEnvs."""

    def _on_rollout_start(self) -> None:
        self.n = self.cap = self.col = 0

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        for i in np.flatnonzero(self.locals["dones"]):
            info = infos[i]
            if "is_capture" in info:
                self.n += 1
                self.cap += info["is_capture"]
                self.col += info["is_collision"]
        return True

    def _on_rollout_end(self) -> None:
        if self.n:
            self.logger.record("rollout/capture_rate", self.cap / self.n)
            self.logger.record("rollout/collision_rate", self.col / self.n)


class TqdmProgress(BaseCallback):
    """A tqdm progress bar on stderr over the planned timesteps (:func:`training.runs.planned_timesteps`, what
    PPO will do), never past them."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self.bar: Any = None

    def _on_training_start(self) -> None:

        self.bar = tqdm(
            total=self.total,
            initial=min(self.num_timesteps, self.total),
            unit="step",
            dynamic_ncols=True,
            mininterval=0.5,
        )

    def _on_step(self) -> bool:
        self.bar.update(max(0, min(self.model.num_timesteps, self.total) - self.bar.n))
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the bar (also when training stops early)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
