"""Evaluation of learned policies, through navgame's one episode loop (:func:`navgame.game.rollout.rollout`).

* :func:`evaluate_adversary`: an adversary (a spec, an :class:`~navgame.policies.Adversary` or an SB3 model)
  against the scenario's robot controller.
* :func:`evaluate_robot`: a robot controller (a spec or a :class:`~navgame.policies.Controller`) against an
  adversary; :func:`evaluate_robots` a table of controllers x adversaries x speed ratios on the same starts.

Both play the scenario's game as the benchmark does: its start distribution, its target motion, its
horizon. Results are counts with rates and 95 % Wilson intervals (:func:`navgame.bench.stats.wilson_interval`).
Episodes use seeds ``seed, seed + 1, ...``; each depends only on its seed, not on the batch.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame.bench.stats import wilson_interval
from navgame.game import scenarios
from navgame.game.rollout import Episodes, rollout
from navgame.policies import Adversary, Controller
from navgame.policies.learned import PolicyAdversary

__all__ = ["EvalResult", "play", "evaluate_adversary", "evaluate_robot", "evaluate_robots", "write_rows"]


@dataclass(frozen=True)
class EvalResult:
    """Outcome counts of evaluation episodes, with rates and 95 % Wilson intervals."""

    episodes: int
    captures: int
    collisions: int
    timeouts: int
    mean_steps: float

    @classmethod
    def of(cls, ep: Episodes) -> EvalResult:
        """The counts of finished episodes."""
        return cls(len(ep), ep.captures, ep.collisions, ep.timeouts, float(np.mean(ep.steps)))

    @property
    def capture_rate(self) -> float:
        """Fraction of captures."""
        return self.captures / self.episodes

    @property
    def collision_rate(self) -> float:
        """Fraction of collisions."""
        return self.collisions / self.episodes

    @property
    def timeout_rate(self) -> float:
        """Fraction of timeouts (the robot was blocked)."""
        return self.timeouts / self.episodes

    def _ci(self, k: int) -> tuple[float, float]:
        lo, hi = wilson_interval(k, self.episodes)
        return (float(lo), float(hi))

    @property
    def capture_ci(self) -> tuple[float, float]:
        """95 % Wilson interval of the capture rate."""
        return self._ci(self.captures)

    @property
    def collision_ci(self) -> tuple[float, float]:
        """95 % Wilson interval of the collision rate."""
        return self._ci(self.collisions)

    @property
    def timeout_ci(self) -> tuple[float, float]:
        """95 % Wilson interval of the timeout rate."""
        return self._ci(self.timeouts)

    def to_dict(self) -> dict[str, Any]:
        """Counts, rates and intervals as a JSON-ready dict (a run's ``final_eval``, a shipped model's card)."""
        return {
            "episodes": self.episodes,
            "captures": self.captures,
            "collisions": self.collisions,
            "timeouts": self.timeouts,
            "capture_rate": self.capture_rate,
            "capture_ci95": list(self.capture_ci),
            "collision_rate": self.collision_rate,
            "collision_ci95": list(self.collision_ci),
            "timeout_rate": self.timeout_rate,
            "mean_steps": self.mean_steps,
        }

    def row(self) -> dict[str, Any]:
        """A table row: for each outcome its count, rate and interval (rounded to 4 digits)."""
        out: dict[str, Any] = {"episodes": self.episodes}
        for name, k, (lo, hi) in (
            ("capture", self.captures, self.capture_ci),
            ("collision", self.collisions, self.collision_ci),
            ("timeout", self.timeouts, self.timeout_ci),
        ):
            out.update(
                {
                    name: k,
                    f"{name}_rate": round(k / self.episodes, 4),
                    f"{name}_lo": round(lo, 4),
                    f"{name}_hi": round(hi, 4),
                }
            )
        out["mean_steps"] = round(self.mean_steps, 1)
        return out

    def summary(self) -> str:
        """One line: the rates with their intervals."""
        lo, hi = self.capture_ci
        clo, chi = self.collision_ci
        return (
            f"capture {self.capture_rate:.3f} [{lo:.3f}, {hi:.3f}], collision {self.collision_rate:.3f} "
            f"[{clo:.3f}, {chi:.3f}], timeout {self.timeout_rate:.3f} over {self.episodes} episodes "
            f"(mean length {self.mean_steps:.0f} steps)"
        )


def play(
    scenario: str,
    speed_ratio: float,
    horizon: int | None,
    robot: str | Controller | None,
    adversary: Any,
    seeds: NDArray[np.int64],
    **overrides: Any,
) -> Episodes:
    """The episodes ``seeds`` of ``scenario`` (with ``horizon`` and further scenario overrides, if given) at
    ``speed_ratio``, played as every world's obstacle cap ``v_robot_max / speed_ratio``: the one mechanism of
    the ratio, as in the benchmark and the envs."""
    ov: dict[str, Any] = dict(overrides)
    if horizon is not None:
        ov["horizon"] = int(horizon)
    sc = scenarios.make(scenario, **ov)
    caps = np.full(seeds.shape[0], sc.params.v_robot_max / float(speed_ratio))
    return rollout(sc, robot, adversary, seeds, v_obstacle_max=caps)


def _seeds(seed: int, episodes: int) -> np.ndarray[Any, np.dtype[np.int64]]:
    if episodes < 1:
        raise ValueError(f"an evaluation needs at least one episode, got {episodes}")
    return np.arange(seed, seed + episodes, dtype=np.int64)


def evaluate_adversary(
    adversary: Any,
    scenario: str = "swarm4",
    speed_ratio: float = 3.0,
    episodes: int = 100,
    seed: int = 1_000_000,
    horizon: int | None = None,
    robot: str | Controller | None = None,
    **overrides: Any,
) -> EvalResult:
    """``episodes`` games of ``scenario`` at ``speed_ratio`` in one batch, the robot the scenario's controller
    (``robot``: another controller spec; scenario ``overrides`` such as ``nominal=True`` pass through).

    ``adversary``: a spec (``"swarm:nu1=3,nu2=5"``, ``"ppo:PATH"``), an :class:`~navgame.policies.Adversary`,
    or an SB3 model (wrapped as a deterministic :class:`~navgame.policies.learned.PolicyAdversary`).
    """
    adv = (
        adversary
        if isinstance(adversary, str | Adversary)
        else PolicyAdversary(adversary, deterministic=True)
    )
    return EvalResult.of(
        play(scenario, speed_ratio, horizon, robot, adv, _seeds(seed, episodes), **overrides)
    )


def evaluate_robot(
    controller: str | Controller,
    scenario: str,
    adversary: str | Adversary,
    speed_ratio: float,
    episodes: int,
    seed: int,
    horizon: int | None = None,
) -> EvalResult:
    """``episodes`` games of ``scenario`` (with its target motion) at ``speed_ratio`` in one batch: the robot
    ``controller`` against ``adversary``."""
    return EvalResult.of(play(scenario, speed_ratio, horizon, controller, adversary, _seeds(seed, episodes)))


def evaluate_robots(
    controllers: Sequence[tuple[str, str | Controller]],
    scenario: str,
    adversaries: Sequence[str],
    ratios: Sequence[float],
    episodes: int,
    seed: int,
    csv_path: str | Path | None = None,
) -> list[dict[str, Any]]:
    """Each ``(label, controller)`` against each adversary at each ratio on ``scenario``, all on the same
    starts (seeds ``seed, seed + 1, ...``); one row each (:meth:`EvalResult.row`), written to ``csv_path`` if
    given (:func:`write_rows`)."""
    rows = []
    for adv in adversaries:
        for r in ratios:
            for label, ctrl in controllers:
                res = evaluate_robot(ctrl, scenario, adv, float(r), episodes, seed)
                spec = ctrl.spec() if isinstance(ctrl, Controller) else str(ctrl)
                rows.append(
                    {
                        "controller": label,
                        "spec": spec,
                        "scenario": scenario,
                        "adversary": adv,
                        "speed_ratio": float(r),
                        **res.row(),
                    }
                )
    if csv_path is not None:
        write_rows(rows, csv_path)
    return rows


def write_rows(rows: Sequence[dict[str, Any]], csv_path: str | Path) -> None:
    """Evaluation rows (dicts with the same keys) as a CSV file with a header; nothing for no rows."""
    if not rows:
        return
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
