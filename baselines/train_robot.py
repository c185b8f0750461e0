"""``navgame train-robot``: train the PPO robot baseline against swarming and blocking obstacles.

The settings are :class:`baselines.robot_config.RobotTrainConfig`, the environment
:mod:`baselines.robot_env` (navgame's :class:`~navgame.envs.vec.RobotVecEnv` with a per-episode mix of
adversaries and a progress-shaping wrapper); here are :func:`train`, its warm starts and the evaluation that
writes ``eval.csv``. PPO's construction, the learn loop with checkpoints,
the run files and the evaluation through :func:`navgame.game.rollout.rollout` are the training core's
(:mod:`training.ppo`, :mod:`training.runs`, :mod:`training.evaluate`), shared with ``navgame train-adversary``.

==================  ===========================================================================================
output in ``DIR``   what it is
==================  ===========================================================================================
``model.zip``       the final SB3 PPO model; use it as ``make_controller("ppo:DIR/model.zip")``
``config.json``     the configuration, the command, package versions, timesteps, training wall time, the
                    evaluation rows
``checkpoints/``    ``rl_model_<T>_steps.zip`` at rollout boundaries every ``checkpoint_every`` timesteps (as
                    ``navgame train-adversary``; ``--resume`` continues from the latest)
``tb/``             TensorBoard logs, with ``rollout/capture_rate`` and ``rollout/collision_rate``
``eval.csv``        capture / collision / timeout counts and rates with Wilson 95 % intervals, per adversary
                    and speed ratio, for the trained robot and for the navigation function on the same starts
==================  ===========================================================================================

Environment
-----------

* Observation and action: :class:`navgame.envs.vec.RobotVecEnv` (``robot_observations``; action in ``[-1, 1]^n``
  times ``v_robot_max``).
* Adversaries: ``--adversary swarm,blocker`` gives each *episode* one of the listed adversaries, chosen by
  the episode's seed (:class:`MixedAdversary`), so every batch mixes them.
* Speed ratios: ``ratios`` (default ``[2, 3]``) is RobotVecEnv's per-episode curriculum: the robot keeps the cap
  of ``--speed-ratio``, the obstacles' cap is set per world.
* Reward: RobotVecEnv's ``+1`` capture, ``-1`` collision, plus a potential-based progress term
  ``progress_shaping * (d_{t-1} - d_t) / rho0`` (``d`` the distance to the target, read from the
  observation), which telescopes over an episode and so leaves the optimal policies of the undiscounted game
  unchanged (:func:`progress_shaping`).

Settings come from the defaults, then ``--config FILE.toml`` (keys = :class:`RobotTrainConfig` fields), then
the command-line flags. ``--resume`` continues from the newest checkpoint in ``DIR`` with ``DIR/config.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines import commands
from baselines.geometry import GeometryFeatures
from baselines.ppo_robot import NF_FEATURES_ATTR, OBSTACLE_SLOTS_ATTR, PPORobotController, load_robot_model
from baselines.robot_config import RobotTrainConfig, resolve_adversary
from baselines.robot_env import make_env, robot_env
from navgame.cli import Command
from navgame.compat import moved
from navgame.game import scenarios
from navgame.policies import make_adversary
from navgame.policies.controllers import SafetyFilter
from navgame.sim.observations import robot_obs_dim, robot_obs_layout
from training.config import flag_changes
from training.evaluate import evaluate_robots, write_rows
from training.imitation import clone, collect_robot_demonstrations
from training.ppo import SharedTrunk, features_extractor, trunk_arch
from training.runs import (
    INTERRUPTED_OUTSIDE_LEARN,
)
from training.trainer import Trainer

__all__ = [
    "warm_start",
    "check_init_model",
    "start_from",
    "RobotTrainer",
    "TRAINER",
    "train",
    "evaluate",
    "add_arguments",
    "run",
    "COMMAND",
]

EVAL_SEED_BASE = 7_000_000_000
"""Evaluation starts use seeds ``EVAL_SEED_BASE + i``: disjoint from training's ``seed * 2**32 + e``."""


# ------------------------------------------------------------------------------------ training


class RobotTrainer(Trainer):
    """``navgame train-robot``: the robot learns (:class:`training.trainer.Trainer`, this side's hooks)."""

    command = "train-robot"
    config = RobotTrainConfig
    config_help = "TOML file with RobotTrainConfig keys"
    tb_log_name = "ppo_robot"
    resume_free = ("eval_episodes", "eval_speed_ratios", "eval_adversaries")
    seed_table_title = (
        "final evaluation of each seed's robot (capture rate pooled over its evaluation cells):"
    )

    def make_env(self, cfg: RobotTrainConfig, ckpt: Path | None) -> Any:
        return make_env(cfg)

    def prepare(self, model: Any, cfg: RobotTrainConfig, fresh: bool) -> None:
        """The observation's settings saved with the model (``ppo:PATH`` observes the same); a fresh model
        starts from ``init_model``'s weights or a clone of the navigation function."""
        setattr(model, NF_FEATURES_ATTR, cfg.nf_features or None)
        setattr(model, OBSTACLE_SLOTS_ATTR, cfg.slots())
        if cfg.init_model and fresh:
            start_from(model, cfg)
        elif cfg.imitate_k and fresh:
            warm_start(model, cfg)

    def evaluate(self, cfg: RobotTrainConfig, out: Path, model_path: Path) -> dict[str, Any] | None:
        """The robot x adversaries x ratios table (:func:`evaluate`, ``eval.csv``), printed."""
        if cfg.eval_episodes <= 0:
            return None
        t0 = time.perf_counter()
        rows = evaluate(
            model_path,
            cfg.scenario_list(),
            cfg.eval_adversaries,
            cfg.eval_speed_ratios,
            cfg.eval_episodes,
            out / "eval.csv",
            safety_layer=cfg.safety_layer,
        )
        for r in rows:
            print(
                f"{r['controller']:6s} on {r['scenario']} vs {r['adversary']:18s} ratio {r['speed_ratio']:g}: capture "
                f"{r['capture_rate']:.2f} [{r['capture_lo']:.2f}, {r['capture_hi']:.2f}], collision "
                f"{r['collision_rate']:.2f} [{r['collision_lo']:.2f}, {r['collision_hi']:.2f}]"
            )
        return {"eval": rows, "eval_wall_s": round(time.perf_counter() - t0, 1)}

    def evaluated(self, cfg: RobotTrainConfig, out: Path) -> bool:
        meta = json.loads((out / "config.json").read_text()) if (out / "config.json").is_file() else {}
        return cfg.eval_episodes <= 0 or "eval" in meta

    def check(self, cfg: RobotTrainConfig) -> None:
        """The scenarios, ``init_model`` and every adversary name, before ``--out`` exists."""
        cfg.check_scenarios()
        if cfg.init_model:
            check_init_model(cfg)
        for name in cfg.scenario_list():
            for spec in {*cfg.adversary_list(), *cfg.eval_adversaries}:
                make_adversary(resolve_adversary(spec, name))

    def seed_counts(self, meta: dict[str, Any]) -> tuple[int, int]:
        mine = [r for r in meta.get("eval") or [] if r.get("controller") == "ppo"]
        return (
            sum(int(r["capture"]) for r in mine),
            sum(int(r["capture"]) + int(r["collision"]) + int(r["timeout"]) for r in mine),
        )

    def changes(self, args: argparse.Namespace) -> dict[str, Any]:
        """The flags' fields; a ``--ratio-range`` replaces the ratio list unless ``--speed-ratios`` is given."""
        changes = flag_changes(args, RobotTrainConfig)
        if changes.get("ratio_range") is not None and "speed_ratios" not in changes:
            changes["speed_ratios"] = None
        return changes

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        super().add_arguments(p)
        p.add_argument(
            "--progress", action="store_true", help=argparse.SUPPRESS
        )  # the default now (old scripts)


TRAINER = RobotTrainer()


def train(
    cfg: RobotTrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = False,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """Train (or resume) the PPO robot; writes the run files into ``out``; returns ``out/model.zip``
    (:meth:`training.trainer.Trainer.train`; the final evaluation is :meth:`RobotTrainer.evaluate`)."""
    TRAINER.train(cfg, out, resume=resume, progress=progress, command=command, verbose=verbose)
    return Path(out) / "model.zip"


def check_init_model(cfg: RobotTrainConfig) -> Any:
    """The robot of ``cfg.init_model``, loaded; a missing or corrupt file, or a robot of another observation
    (navigation-function features, obstacle slots, size), feature layer or network than ``cfg`` trains, is an
    error naming the fix (checked before any work: ``run`` and the robot league call it first)."""

    other = load_robot_model(cfg.init_model)
    params = scenarios.make(cfg.scenario_list()[0]).params
    mine = {
        NF_FEATURES_ATTR: cfg.nf_features or None,
        OBSTACLE_SLOTS_ATTR: cfg.slots(),
        "observation size": robot_obs_dim(params, cfg.nf_features or None, cfg.slots()),
        "geometry_features": cfg.geometry_features,
        "shared_trunk": cfg.shared_trunk,
        "net_arch": list(cfg.net_arch),
    }
    theirs = {
        NF_FEATURES_ATTR: getattr(other, NF_FEATURES_ATTR, None),
        OBSTACLE_SLOTS_ATTR: getattr(other, OBSTACLE_SLOTS_ATTR, None),
        "observation size": int(other.observation_space.shape[0]),
        "geometry_features": isinstance(features_extractor(other.policy), GeometryFeatures),
        "shared_trunk": isinstance(other.policy.features_extractor, SharedTrunk),
        "net_arch": trunk_arch(other.policy),
    }
    for key, val in mine.items():
        if theirs[key] != val:
            raise ValueError(
                f"init_model {cfg.init_model!r} has {key} = {theirs[key]}, this run {val}: set the run's {key} "
                "to the model's (the shipped robots: separate networks, --no-shared-trunk / shared_trunk = false), "
                "or start from a robot trained with the same scenarios, obstacle slots, features and network"
            )
    return other


def start_from(model: Any, cfg: RobotTrainConfig) -> None:
    """Copy the weights of the robot ``cfg.init_model`` (checked by :func:`check_init_model`) into the fresh
    ``model``."""
    other = check_init_model(cfg)
    model.set_parameters(other.get_parameters(), exact_match=True, device="cpu")
    print(f"started from the weights of {cfg.init_model}")


def warm_start(model: Any, cfg: RobotTrainConfig) -> None:
    """Behaviour-clone the navigation function at ``cfg.imitate_k`` into the fresh policy (demonstrations on
    their own episode seeds)."""

    demo_env = robot_env(cfg, cfg.seed + 7_919)
    slot = robot_obs_layout(*cfg.observed())["clearance"].start

    def weights(o: np.ndarray) -> np.ndarray | None:
        if not cfg.imitate_near_weight:
            return None
        return 1.0 + cfg.imitate_near_weight * np.exp(-np.maximum(o[:, slot], 0.0) / 0.05)

    obs, act = collect_robot_demonstrations(demo_env, cfg.imitate_k, cfg.imitate_samples)
    before, after = clone(
        model, obs, act, cfg.imitate_epochs, batch=cfg.imitate_batch, seed=cfg.seed, weights=weights(obs)
    )
    print(
        f"warm start: cloned navfn:k={cfg.imitate_k:g} from {len(obs)} pairs, MSE {before:.3f} -> {after:.3f}"
    )
    for r in range(cfg.imitate_rounds):  # DAgger: the student's states, the teacher's labels, aggregated
        o2, a2 = collect_robot_demonstrations(demo_env, cfg.imitate_k, cfg.imitate_samples, student=model)
        obs, act = np.concatenate([obs, o2]), np.concatenate([act, a2])
        before, after = clone(  # minibatches of 4096, see imitate_batch
            model, obs, act, cfg.imitate_epochs, batch=4096, seed=cfg.seed + r + 1, weights=weights(obs)
        )
        print(f"DAgger round {r + 1}: {len(obs)} pairs, MSE {before:.3f} -> {after:.3f}")


# ---------------------------------------------------------------------------------- evaluation


def evaluate(
    model_path: str | Path,
    scenario: str | Sequence[str],
    adversaries: Sequence[str],
    ratios: Sequence[float],
    episodes: int,
    csv_path: str | Path | None = None,
    baselines: Sequence[str] = ("navfn",),
    safety_layer: float = 0.0,
) -> list[dict[str, Any]]:
    """The trained robot (and, with ``safety_layer``, the robot behind the safety filter, ``ppo+nfsafe``) and
    ``baselines`` (``"navfn"``: the scenario's own controller) against each adversary at each ratio, on the same
    starts (seeds ``EVAL_SEED_BASE + i``), on ``scenario`` or each of several, through
    :func:`training.evaluate.evaluate_robots`; rows written to ``csv_path`` if given."""

    rows: list[dict[str, Any]] = []
    names = [scenario] if isinstance(scenario, str) else list(scenario)
    for name in names:
        own = scenarios.make(name).controller
        ctrls: list[tuple[str, Any]] = [("ppo", PPORobotController(model_path))]
        if safety_layer:
            ctrls.append(("ppo+nfsafe", SafetyFilter(PPORobotController(model_path), layer=safety_layer)))
        ctrls += [(b, own if b == "navfn" else b) for b in baselines]
        advs = [resolve_adversary(a, name) for a in adversaries]
        rows += evaluate_robots(ctrls, name, advs, ratios, episodes, EVAL_SEED_BASE)
    if csv_path is not None:
        write_rows(rows, csv_path)
    return rows


# ------------------------------------------------------------------------------------------ CLI

add_arguments = TRAINER.add_arguments
config_from_args = TRAINER.config_from_args
command_line = TRAINER.command_line
train_seed = TRAINER.train_seed
run = TRAINER.run


COMMAND = Command(
    help=commands.TRAIN_ROBOT.help,
    add_arguments=add_arguments,
    run=run,
    interrupted=INTERRUPTED_OUTSIDE_LEARN,
    simulates=True,
)


__getattr__ = moved(
    __name__,
    {
        "MixedAdversary": "baselines.robot_env",
        "ProgressShaping": "baselines.robot_env",
        "progress_shaping": "baselines.robot_env",
    },
)
"""Names that moved out of this module in 0.3 still import from here, with a DeprecationWarning."""
