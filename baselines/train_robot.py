"""``navgame train-robot``: train the PPO robot baseline against swarming and blocking obstacles.

Read top to bottom: the hyperparameters (:class:`RobotTrainConfig`), the environment (navgame's
:class:`~navgame.envs.vec.RobotVecEnv` with a per-episode mix of adversaries and a progress-shaping wrapper),
:func:`train` and the evaluation that writes ``eval.csv``. PPO's construction, the learn loop with checkpoints,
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
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

from baselines import commands
from baselines.geometry import GeometryFeatures
from baselines.ppo_robot import NF_FEATURES_ATTR, OBSTACLE_SLOTS_ATTR, PPORobotController, load_robot_model
from navgame.cli import Command, show_progress
from navgame.envs.batch import LogUniform
from navgame.envs.concat import ConcatVecEnv
from navgame.envs.vec import RobotVecEnv
from navgame.game import scenarios
from navgame.policies import Adversary, make_adversary
from navgame.policies.controllers import SafetyFilter
from navgame.sim import BatchSim, reset_hook
from navgame.sim.observations import robot_obs_dim, robot_obs_layout
from training import ppo, runs
from training.config import ConfigError, PPOConfig, add_field_flags, flag_changes, split_specs
from training.evaluate import evaluate_robots, write_rows
from training.imitation import clone, collect_robot_demonstrations
from training.runs import (
    INTERRUPTED_OUTSIDE_LEARN,
    RunFile,
    latest_checkpoint,
    resume_command,
    says_how_to_resume,
    start_or_resume,
)
from training.seeds import add_run_arguments, check_run_args, run_seed_set, seed_table

__all__ = [
    "RobotTrainConfig",
    "MixedAdversary",
    "resolve_adversary",
    "ProgressShaping",
    "progress_shaping",
    "robot_env",
    "make_env",
    "warm_start",
    "check_init_model",
    "start_from",
    "train",
    "evaluate",
    "add_arguments",
    "run",
    "COMMAND",
]

EVAL_SEED_BASE = 7_000_000_000
"""Evaluation starts use seeds ``EVAL_SEED_BASE + i``: disjoint from training's ``seed * 2**32 + e``."""


# ------------------------------------------------------------------------------------ config


@dataclass
class RobotTrainConfig(PPOConfig):
    """Every setting of a robot training run (the fields of :class:`~training.config.PPOConfig` and these;
    logged to ``config.json``). Timesteps are robot-steps (one world for one step). A TOML file may nest its
    keys in a ``[train_robot]`` table."""

    TOML_TABLE = "train_robot"

    # --- the game
    scenarios: list[str] = field(default_factory=list)
    """Train over several scenarios at once (``["swarm4", "fig4", "random:m=2", ...]``): the worlds split
    evenly among them (one :class:`~navgame.envs.vec.RobotVecEnv` each, in a
    :class:`~navgame.envs.concat.ConcatVecEnv`), and the final evaluation runs on each; empty: ``scenario``
    alone."""
    obstacle_slots: int = 0
    """Observe this many obstacle slots, nearest first, phantoms in the empty ones
    (:func:`navgame.sim.observations.pad_robot_observations`; the model's zip records it, so ``ppo:PATH``
    plays any number of obstacles); 0: the largest ``m`` of :attr:`scenarios` when they are set, else the
    scenario's ``m`` in index order (the shipped swarm4 robots)."""
    adversary: str = "swarm,blocker"
    """Comma-separated adversary specs; each episode gets one, by its seed (bare names that are the
    scenario's own adversary get its options: see :func:`resolve_adversary`)."""
    speed_ratio: float = 3.0
    """The robot's speed cap is ``speed_ratio * v_obstacle_max`` of the scenario."""
    ratios: list[float] | None = field(default_factory=lambda: [2.0, 3.0])
    """Per-episode speed ratios (RobotVecEnv's curriculum); ``None``: all at ``speed_ratio``."""
    ratio_range: list[float] | None = None
    """``[lo, hi]``: every episode draws its ratio log-uniformly from this range instead of ``ratios``."""
    horizon: int | None = 600
    """Episode length in steps during training (``None``: the scenario's); evaluation uses the scenario's."""
    progress_shaping: float = 1.0
    """Weight of the potential-based progress term (:func:`progress_shaping`; 0: off)."""
    phi_shaping: float = 0.0
    """RobotVecEnv's ``reward_shaping`` (potential-based on phi; 0: off)."""
    collision_penalty: float = 1.0
    """The robot's loss at a collision (a capture is worth 1); safe robots train with 10 or more."""
    nf_features: float = 0.0
    """The ``k`` of the navigation-function features (phi, direction of ``-grad phi``) appended to the
    observation; 0: none. Recorded in the model's zip, so ``ppo:PATH`` observes them too."""
    geometry_features: bool = False
    """Compute each obstacle's (and the boundary's) clearance, log clearance, direction away and closing speed
    inside the network from the plain observation (:class:`baselines.geometry.GeometryFeatures`; no
    navigation-function information). Stored in the model's zip by SB3."""
    init_model: str = ""
    """Start a fresh run from this robot's weights (a ``navgame train-robot`` ``model.zip`` of the same
    observation and network: the robot league's later rounds) instead of the warm start; empty: off."""
    imitate_k: float = 0.0
    """Warm start (fresh runs): behaviour-clone the navigation function at this ``k`` (its direction held over
    each step, :func:`training.imitation.collect_robot_demonstrations`) before PPO; 0: off."""
    imitate_samples: int = 200_000
    """Observation-action pairs of the warm start."""
    imitate_epochs: int = 10
    """Passes over them."""
    imitate_batch: int = 4096
    """Minibatch size of the warm start's first fit (smaller: more Adam steps per pass over the data). The
    DAgger rounds fit in minibatches of 4096 whatever this says (the recipe the shipped robots were trained
    with)."""
    imitate_near_weight: float = 0.0
    """Weight the warm start's pairs by ``1 + w exp(-c / 0.05)``, ``c`` the robot's clearance over rho0 (the
    observation's clearance slot): the clone's errors matter next to obstacles, where the teacher turns
    sharply; 0: unweighted."""
    imitate_rounds: int = 0
    """DAgger rounds after the first fit: the student drives, the navigation function labels, another
    ``imitate_samples`` pairs join the data and the student is fitted again."""
    safety_layer: float = 0.0
    """Train behind the navigation-function safety filter with this layer (units of rho0; 0: off); run the
    model as ``nfsafe:ppo:PATH,layer=L`` (:class:`navgame.policies.controllers.SafetyFilter`)."""
    # --- the run and PPO (defaults that differ from PPOConfig's)
    n_worlds: int = 32
    """Worlds simulated at once."""
    log_std_init: float = -0.5
    """Initial log standard deviation of the Gaussian policy."""
    # --- the final evaluation
    eval_episodes: int = 100
    """Episodes per (controller, adversary, ratio) cell of the final evaluation (0: skip it)."""
    eval_ratios: list[float] = field(default_factory=lambda: [2.0, 3.0])
    """Speed ratios of the final evaluation."""
    eval_adversaries: list[str] = field(default_factory=lambda: ["swarm", "blocker"])
    """Adversaries of the final evaluation (resolved as :func:`resolve_adversary` says)."""

    def checks(self) -> dict[str, bool]:
        """:meth:`PPOConfig.checks` and this config's own fields."""
        return {
            **super().checks(),
            "eval_episodes": self.eval_episodes >= 0,
            "adversary": bool(split_specs(self.adversary)),
            "eval_ratios": all(float(r) > 0 for r in self.eval_ratios),
            "ratio_range": self.ratio_range is None
            or (len(self.ratio_range) == 2 and 0 < self.ratio_range[0] <= self.ratio_range[1]),
            "collision_penalty": self.collision_penalty >= 0,
            "nf_features": self.nf_features == 0 or self.nf_features >= 1,
            "safety_layer": 0 <= self.safety_layer < 1,
            "imitate_k": self.imitate_k == 0 or self.imitate_k >= 1,
            "imitate_samples": self.imitate_samples >= 1,
            "imitate_epochs": self.imitate_epochs >= 0,
            "imitate_rounds": self.imitate_rounds >= 0,
            "imitate_near_weight": self.imitate_near_weight >= 0,
            "imitate_batch": self.imitate_batch >= 1,
            "obstacle_slots": self.obstacle_slots >= 0,
        }

    def scenario_list(self) -> list[str]:
        """The scenarios of the run: :attr:`scenarios`, or ``[scenario]``."""
        return list(self.scenarios) or [self.scenario]

    def check_scenarios(self) -> None:
        """The scenarios exist, share their dimension ``n`` and each gets a world; else a one-line error."""

        names = self.scenario_list()
        dims = {name: scenarios.make(name).params.n for name in names}
        if len(set(dims.values())) > 1:
            raise ValueError(
                f"scenarios must all have the same dimension n, got {dims}: train one robot per n"
            )
        if self.n_worlds < len(names):
            raise ValueError(
                f"n_worlds ({self.n_worlds}) must be at least the number of scenarios ({len(names)}): raise it"
            )

    def slots(self) -> int | None:
        """The robot's obstacle slots (:attr:`obstacle_slots`; with several scenarios and 0, their largest
        ``m``); None: the scenario's ``m`` in index order."""
        if self.obstacle_slots:
            return self.obstacle_slots
        if not self.scenarios:
            return None

        return max(scenarios.make(name).params.m for name in self.scenarios)

    def observed(self) -> tuple[int, int]:
        """``(obstacles observed, n)``: the robot observation's obstacle count (:meth:`slots`, or the
        scenario's ``m``) and dimension, for :func:`navgame.sim.observations.robot_obs_layout`."""

        params = scenarios.make(self.scenario_list()[0]).params
        return self.slots() or params.m, params.n

    def extra_policy_kwargs(self) -> dict[str, Any]:
        """With :attr:`geometry_features`: the :class:`~baselines.geometry.GeometryFeatures` extractor for the
        scenario's ``m`` and ``n``."""
        if not self.geometry_features:
            return {}

        m, n = self.observed()
        return {"features_extractor_class": GeometryFeatures, "features_extractor_kwargs": {"m": m, "n": n}}

    def adversary_list(self) -> list[str]:
        """The adversary specs of :attr:`adversary`."""
        return split_specs(self.adversary)

    @classmethod
    def check_types(cls, kw: dict[str, Any], source: str) -> None:
        """The evaluation's settings are lists."""
        for key in ("eval_ratios", "eval_adversaries", "scenarios"):
            if key in kw and not isinstance(kw[key], list):
                raise ConfigError(f"{source}: {key} must be a list, got {kw[key]!r}")
        if not all(isinstance(x, str) for x in kw.get("scenarios", [])):
            raise ConfigError(
                f"{source}: scenarios must be a list of scenario names, got {kw['scenarios']!r}"
            )


def resolve_adversary(spec: str, scenario: str) -> str:
    """A bare adversary name that is the scenario's own adversary gets the scenario's calibrated options.

    ``swarm4``'s swarm is ``swarm:nu1=3,nu2=5`` (the potential's minimum at 0.4 rho0); plain ``swarm`` there
    means that one, not the class defaults. Specs with options are used as given.
    """

    own = scenarios.make(scenario).adversary
    if ":" not in spec and own.partition(":")[0] == spec:
        return own
    return spec


# ------------------------------------------------------------------------------- environment


class MixedAdversary(Adversary):
    """Several adversaries at once: world ``b``'s current episode uses ``adversaries[seed_b % k]``.

    Every adversary acts on the whole batch and the rows are picked per world; the choice depends only on the
    episode's seed, so it is batch-independent and changes from episode to episode.
    """

    name = "mixed"

    def __init__(self, specs: Sequence[str | Adversary]) -> None:
        if not specs:
            raise ValueError("MixedAdversary needs at least one adversary")
        self.adversaries = [make_adversary(s) for s in specs]
        self.specs = [s if isinstance(s, str) else s.spec() for s in specs]

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        for a in self.adversaries:
            reset_hook(a, sim, mask)

    def which(self, sim: BatchSim) -> NDArray[np.int64]:
        """Index of the adversary each world uses, (B,)."""
        return np.asarray(sim.state.seeds % len(self.adversaries), dtype=np.int64)

    def act(self, sim: BatchSim) -> NDArray[np.float64]:
        if len(self.adversaries) == 1:
            return np.asarray(self.adversaries[0].act(sim), dtype=np.float64)
        idx = self.which(sim)
        out = np.zeros_like(sim.state.obstacles)
        for i, a in enumerate(self.adversaries):
            rows = idx == i
            if rows.any():
                out[rows] = np.asarray(a.act(sim), dtype=np.float64)[rows]
        return out

    def spec(self) -> str:
        return ",".join(self.specs)


class ProgressShaping(VecEnvWrapper):
    """``venv`` with ``weight * (d_{t-1} - d_t)`` added to the reward, ``d`` the robot-target distance over rho0
    (:func:`progress_shaping`)."""

    def __init__(self, venv: Any, n: int, weight: float = 1.0) -> None:
        super().__init__(venv)
        self._n = n
        self._weight = weight
        self._d = np.zeros(self.num_envs)

    def _dist(self, obs: Any) -> NDArray[np.float64]:
        return np.linalg.norm(np.asarray(obs, np.float64)[..., self._n : 2 * self._n], axis=-1)

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._d = self._dist(obs)
        return obs

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        d_new = self._dist(obs)
        d_end = d_new.copy()
        for b in np.flatnonzero(dones):
            d_end[b] = self._dist(infos[b]["terminal_observation"])
        rew = rew + (self._weight * (self._d - d_end)).astype(np.float32)
        self._d = d_new
        return obs, rew, dones, infos


def progress_shaping(venv: Any, n: int, weight: float = 1.0) -> Any:
    """Wrap ``venv`` so that ``weight * (d_{t-1} - d_t)`` is added to the reward, ``d`` the robot-target
    distance over rho0.

    ``d`` is read from the robot observation (slice ``n:2n`` is ``(x_T - x) / rho0``); at an episode's end
    ``d_t`` comes from ``terminal_observation``. The term telescopes to ``weight * (d_0 - d_T)`` per episode:
    potential-based shaping (Ng et al. 1999) that only densifies the sparse capture / collision signal.
    """
    return ProgressShaping(venv, n, weight)


def robot_env(cfg: RobotTrainConfig, seed: int) -> Any:
    """The game of the run: :class:`navgame.envs.vec.RobotVecEnv` with the adversary mix, episode seeds from
    ``seed``; over several :attr:`~RobotTrainConfig.scenarios`, one such env per scenario (the worlds split
    evenly, the first ones taking the remainder) in a :class:`~navgame.envs.concat.ConcatVecEnv`."""

    cfg.check_scenarios()
    names = cfg.scenario_list()
    share, extra = divmod(cfg.n_worlds, len(names))
    envs = [
        RobotVecEnv(
            name,
            n_worlds=share + (i < extra),
            adversary=MixedAdversary([resolve_adversary(a, name) for a in cfg.adversary_list()]),
            speed_ratio=cfg.speed_ratio,
            ratios=LogUniform(*map(float, cfg.ratio_range)) if cfg.ratio_range else cfg.ratios,  # range wins
            reward_shaping=cfg.phi_shaping,
            seed=seed,
            overrides=cfg.scenario_overrides() or None,
            collision_penalty=cfg.collision_penalty,
            nf_features=cfg.nf_features or None,
            safety_layer=cfg.safety_layer,
            obstacle_slots=cfg.slots(),
        )
        for i, name in enumerate(names)
    ]
    return ConcatVecEnv(envs) if cfg.scenarios else envs[0]


def make_env(cfg: RobotTrainConfig) -> Any:
    """The training VecEnv: :func:`robot_env`, ``VecMonitor`` (episode statistics with ``is_capture`` /
    ``is_collision``) and the progress shaping."""

    env = robot_env(cfg, cfg.seed)
    venv: Any = VecMonitor(env, info_keywords=("is_capture", "is_collision"))
    if cfg.progress_shaping:
        venv = progress_shaping(venv, env.n, cfg.progress_shaping)
    return venv


# ------------------------------------------------------------------------------------ training


def train(
    cfg: RobotTrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = False,
    command: str | None = None,
    verbose: int = 0,
) -> Path:
    """Train (or resume) the PPO robot; writes the run files into ``out``; returns ``out/model.zip``.

    PPO, checkpoints, resume and the run's ``config.json`` are the training core's (:mod:`training.ppo`,
    :mod:`training.runs`), as for ``navgame train-adversary``: checkpoints at rollout boundaries every
    ``checkpoint_every`` timesteps, ``--resume`` continues from the latest one up to the same total.
    """

    out = Path(out)

    # 1. a fresh run or the latest checkpoint
    ckpt = start_or_resume(out, resume)

    # 2. environment and model
    env = make_env(cfg)
    model = ppo.open_model(cfg, env, out, ckpt, verbose=verbose)
    setattr(model, NF_FEATURES_ATTR, cfg.nf_features or None)  # saved in the zip: ppo:PATH observes them too
    setattr(model, OBSTACLE_SLOTS_ATTR, cfg.slots())  # and observes these slots
    if cfg.init_model and ckpt is None:
        start_from(model, cfg)
    elif cfg.imitate_k and ckpt is None:
        warm_start(model, cfg)
    run_file = RunFile(out, cfg)
    run_file.start(command, model.num_timesteps, env.num_envs)

    # 3. learn: checkpoints at rollout boundaries, outcome rates in tb, optional progress bar
    wall = ppo.learn(model, cfg, out, progress=progress, tb_log_name="ppo_robot")
    run_file.finish(model.num_timesteps, wall)
    env.close()
    return out / "model.zip"


def check_init_model(cfg: RobotTrainConfig) -> Any:
    """The robot of ``cfg.init_model``, loaded; a missing or corrupt file, or a robot of another observation
    (navigation-function features, obstacle slots, size), feature layer or network than ``cfg`` trains, is an
    error naming the fix (checked before any work: ``run`` and the robot league call it first)."""

    other = load_robot_model(cfg.init_model)
    params = scenarios.make(cfg.scenario_list()[0]).params
    arch = other.policy.net_arch
    mine = {
        NF_FEATURES_ATTR: cfg.nf_features or None,
        OBSTACLE_SLOTS_ATTR: cfg.slots(),
        "observation size": robot_obs_dim(params, cfg.nf_features or None, cfg.slots()),
        "geometry_features": cfg.geometry_features,
        "net_arch": list(cfg.net_arch),
    }
    theirs = {
        NF_FEATURES_ATTR: getattr(other, NF_FEATURES_ATTR, None),
        OBSTACLE_SLOTS_ATTR: getattr(other, OBSTACLE_SLOTS_ATTR, None),
        "observation size": int(other.observation_space.shape[0]),
        "geometry_features": isinstance(other.policy.features_extractor, GeometryFeatures),
        "net_arch": list(arch["pi"] if isinstance(arch, dict) else arch),
    }
    for key, val in mine.items():
        if theirs[key] != val:
            raise ValueError(
                f"init_model {cfg.init_model!r} has {key} = {theirs[key]}, this run {val}: start from a robot "
                "trained with the same scenarios, obstacle slots, features and net_arch, or drop init_model"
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


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``navgame train-robot``: one per :class:`RobotTrainConfig` field (its docstring the help; lists
    comma-separated, ``none`` for an optional one), which override ``--config``, which overrides the
    defaults."""
    p.add_argument("--config", default=None, help="TOML file with RobotTrainConfig keys")
    p.add_argument(
        "--out", required=True, help="run directory (model.zip, config.json, checkpoints, tb, eval.csv)"
    )
    add_field_flags(p, RobotTrainConfig)
    add_run_arguments(p)
    p.add_argument("--progress", action="store_true", help=argparse.SUPPRESS)  # the default now (old scripts)


def config_from_args(args: argparse.Namespace) -> RobotTrainConfig:
    """defaults < the run's saved config (with ``--resume``) < ``--config FILE`` < explicit flags (a
    ``--ratio-range`` replaces the ratio list unless ``--ratios`` is given too)."""
    changes = flag_changes(args, RobotTrainConfig)
    if changes.get("ratio_range") is not None and "ratios" not in changes:
        changes["ratios"] = None
    return RobotTrainConfig.for_run(
        args.out,
        args.resume,
        args.config,
        changes,
        getattr(args, "override", False),
        free=("eval_episodes", "eval_ratios", "eval_adversaries"),
    )


def command_line(args: argparse.Namespace) -> str:
    """The canonical command that reruns ``args`` (with ``--resume`` / ``--override`` when given)."""
    return runs.command_line("train-robot", args, ("config", *RobotTrainConfig.field_names()))


def train_seed(cfg_dict: dict[str, Any], out: str, command: str) -> str:
    """One seed's run (a Ray task or a local call): trains or resumes ``out`` and evaluates its model, unless
    that is done; returns the model path."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    outp = Path(out)
    cfg = RobotTrainConfig.from_dict(cfg_dict)
    meta = json.loads((outp / "config.json").read_text()) if (outp / "config.json").is_file() else {}
    if not (outp / "model.zip").exists() or (cfg.eval_episodes > 0 and "eval" not in meta):
        _train_and_evaluate(cfg, outp, latest_checkpoint(outp) is not None, False, command, 0)
    return str(outp / "model.zip")


def run(args: argparse.Namespace) -> int:
    """``navgame train-robot``: everything is checked (config, resume, scenario, adversaries, ``--out``) before
    any work; Ctrl-C or SIGTERM keeps a checkpoint and says how to resume."""

    try:
        cfg = config_from_args(args)
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    cfg.check_scenarios()
    if cfg.init_model:  # a missing, corrupt or unfitting model fails before --out exists
        check_init_model(cfg)
    for name in cfg.scenario_list():  # unknown names fail before --out exists
        for spec in {*cfg.adversary_list(), *cfg.eval_adversaries}:
            make_adversary(resolve_adversary(spec, name))
    seeds = check_run_args(args)
    if not seeds:
        with says_how_to_resume(f"resume with: {resume_command('train-robot', args.out)}"):
            _train_and_evaluate(
                cfg, Path(args.out), args.resume, show_progress(args), command_line(args), args.verbose
            )
        return 0
    done = run_seed_set(train_seed, cfg, args, seeds, command_line)
    counts = {}
    for sd in seeds:
        rows = json.loads((Path(done[sd]).parent / "config.json").read_text()).get("eval") or []
        mine = [r for r in rows if r.get("controller") == "ppo"]
        counts[sd] = (
            sum(int(r["capture"]) for r in mine),
            sum(int(r["capture"]) + int(r["collision"]) + int(r["timeout"]) for r in mine),
        )
    print("final evaluation of each seed's robot (capture rate pooled over its evaluation cells):")
    print("\n".join(seed_table(counts)))
    return 0


def _train_and_evaluate(
    cfg: RobotTrainConfig, out: Path, resume: bool, progress: bool, command: str, verbose: int
) -> Path:
    """:func:`train`, then the final evaluation (``eval.csv``, the run's ``config.json``), printed."""

    model = train(cfg, out, resume=resume, progress=progress, command=command, verbose=verbose)
    meta = json.loads((out / "config.json").read_text())
    print(f"{meta['final_timesteps']} timesteps in {meta['train_wall_s']} s of training -> {model}")
    if cfg.eval_episodes > 0:
        t0 = time.perf_counter()
        rows = evaluate(
            model,
            cfg.scenario_list(),
            cfg.eval_adversaries,
            cfg.eval_ratios,
            cfg.eval_episodes,
            out / "eval.csv",
            safety_layer=cfg.safety_layer,
        )
        RunFile(out, cfg).write(eval=rows, eval_wall_s=round(time.perf_counter() - t0, 1))
        for r in rows:
            print(
                f"{r['controller']:6s} on {r['scenario']} vs {r['adversary']:18s} ratio {r['speed_ratio']:g}: capture "
                f"{r['capture_rate']:.2f} [{r['capture_lo']:.2f}, {r['capture_hi']:.2f}], collision "
                f"{r['collision_rate']:.2f} [{r['collision_lo']:.2f}, {r['collision_hi']:.2f}]"
            )
    return model


COMMAND = Command(
    help=commands.TRAIN_ROBOT.help,
    add_arguments=add_arguments,
    run=run,
    interrupted=INTERRUPTED_OUTSIDE_LEARN,
)
