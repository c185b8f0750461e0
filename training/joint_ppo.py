"""PPO on a joint adversary (after its distillation): ``navgame train-joint``.

The policy is a joint model (:mod:`navgame.policies.joint_net`: the obstacles as a set of tokens, a
centralised value on the whole world), usually the student of ``navgame distill``; PPO improves it against a
mix of robots and scenarios at once: one :class:`~navgame.envs.vec.ObstacleVecEnv` per (scenario, robot) pair
in its joint mode (one SB3 slot per world, ``joint_slots``), all in one
:class:`~navgame.envs.concat.ConcatVecEnv`, every world at its own speed ratio drawn log-uniformly from
``ratio_range`` per episode. The reward is the obstacles' (``-1`` at capture, ``+collision_reward`` at a
collision), with the potential-based distance shaping of :class:`~navgame.envs.vec.ObstacleVecEnv`.

A distilled actor meets an untrained critic: for the first ``critic_warmup`` timesteps only the value head
learns (the shared encoder, the action head and the log standard deviations are frozen), so the first policy
updates follow a critic that knows the distilled policy's returns. Checkpoints, Ctrl-C, ``--resume`` and
TensorBoard are :func:`training.ppo.learn`'s, and ``--seeds 0-2 --jobs 2`` trains a set
(:class:`training.trainer.Trainer`); the run's evaluation is the student evaluation of
:func:`training.distill.evaluate_student` (held-out ``eval_seed`` starts), before and after.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed

from navgame.cli import Command
from navgame.envs.batch import LogUniform
from navgame.envs.concat import ConcatVecEnv
from navgame.envs.vec import ObstacleVecEnv
from navgame.game.scenarios import make
from navgame.policies.joint import joint_of
from navgame.policies.learned import load_sb3_model
from training import commands
from training.config import ConfigError, PPOConfig
from training.distill import DistillConfig, bar_separated, evaluate_student
from training.ppo import NavPPO, ppo_settings
from training.runs import INTERRUPTED_OUTSIDE_LEARN, RunFile
from training.teacher import fits
from training.trainer import Trainer

__all__ = ["JointPPOConfig", "JointTrainer", "CriticWarmup", "make_env", "train", "TRAINER"]

_UNUSED = ("scenario", "speed_ratio", "speed_ratios", "net_arch", "shared_trunk", "activation")
"""PPOConfig fields this trainer does not use (the policy is the init model's; the mix has its own names)."""


@dataclass
class JointPPOConfig(PPOConfig):
    """``navgame train-joint``'s settings (PPO's, with their SB3 names, and the game's)."""

    TOML_TABLE = "joint"

    init: str = ""
    """The joint model to improve (navgame distill's ``DIR/model.zip``); required."""
    scenarios: str = DistillConfig.scenarios
    """'|'-separated scenarios of the mix."""
    robots: str = DistillConfig.robots
    """'|'-separated robots of the mix (one that does not fit a scenario is skipped there)."""
    ratio_range: list[float] | None = None
    """Speed ratios ``low,high``, log-uniform per world and episode (``None``: 1,8)."""
    horizon: int | None = 1200
    """Episode length in steps."""
    n_worlds: int = 4
    """Worlds per (scenario, robot) pair."""
    n_steps: int = 256
    """Steps per world in one rollout."""
    batch_size: int = 2048
    """Minibatch size."""
    n_epochs: int = 4
    """Passes over each rollout."""
    learning_rate: float = 5e-5
    """Adam step size (small: the policy starts distilled)."""
    gamma: float = 0.995
    """Discount factor."""
    clip_range: float = 0.1
    """PPO's clipping of the probability ratio."""
    log_std_init: float | None = -2.0
    """Log standard deviation the run starts with (``None``: the init model's)."""
    distance_shaping: float = 1.0
    """Weight of the potential-based distance shaping (:class:`navgame.envs.vec.ObstacleVecEnv`)."""
    collision_reward: float = 1.0
    """The obstacles' reward when the robot collides."""
    critic_warmup: int = 100_000
    """Timesteps at the start in which only the value head learns."""
    timesteps: int = 1_000_000
    """Total timesteps (world-steps)."""
    checkpoint_every: int = 50_000
    """Save a checkpoint every this many timesteps."""
    eval_speed_ratios: list[float] | None = None
    """Speed ratios of the evaluation before and after (``None``: navgame distill's)."""
    eval_episodes: int = 16
    """Evaluation starts per cell."""
    eval_seed: int = 555
    """Base seed of the evaluation starts (not the benchmark's 777)."""
    eval_scenarios: str = "swarm4|fig4"
    """'|'-separated scenarios of the evaluation."""

    def checks(self) -> dict[str, bool]:
        rr = self.ratio_range
        return {
            **super().checks(),
            "ratio_range": rr is None or (len(rr) == 2 and 0 < rr[0] <= rr[1] and math.isfinite(rr[1])),
            "critic_warmup": self.critic_warmup >= 0,
        }

    def ratios_range(self) -> tuple[float, float]:
        rr = self.ratio_range or [1.0, 8.0]
        return float(rr[0]), float(rr[1])

    def as_distill(self) -> DistillConfig:
        """The evaluation settings, for :func:`training.distill.evaluate_student`."""
        d = DistillConfig(
            robots=self.robots,
            horizon=self.horizon or 1200,
            eval_episodes=self.eval_episodes,
            eval_seed=self.eval_seed,
            eval_scenarios=self.eval_scenarios,
        )
        if self.eval_speed_ratios:
            d.eval_speed_ratios = list(self.eval_speed_ratios)
        return d


def make_env(cfg: JointPPOConfig, slots: int, action: str = "velocity") -> ConcatVecEnv:
    """The mix (module docstring) as one VecEnv of joint slots, its actions read as ``action``."""
    lo, hi = cfg.ratios_range()
    envs = []
    for s in bar_separated(cfg.scenarios):
        scen = make(s, horizon=cfg.horizon) if cfg.horizon else make(s)
        for robot in bar_separated(cfg.robots):
            if not fits(scen, robot):
                continue
            envs.append(
                ObstacleVecEnv(
                    scen,
                    n_worlds=cfg.n_worlds,
                    speed_ratios=LogUniform(lo, hi),
                    controller=robot,
                    distance_shaping=cfg.distance_shaping,
                    collision_reward=cfg.collision_reward,
                    seed=cfg.seed,
                    joint_slots=slots,
                    joint_action=action,
                )
            )
    if not envs:
        raise ConfigError("no robot of robots fits any scenario of scenarios")
    return ConcatVecEnv(envs)


class CriticWarmup(BaseCallback):
    """Freeze everything but the value head until ``timesteps`` (module docstring)."""

    def __init__(self, timesteps: int) -> None:
        super().__init__()
        self.until = int(timesteps)
        self._frozen: list[torch.nn.Parameter] = []

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.until:
            pol = self.model.policy
            self._frozen = [
                p
                for name, p in pol.named_parameters()
                if not name.startswith("value_net") and p.requires_grad
            ]
            for p in self._frozen:
                p.requires_grad_(False)

    def _on_rollout_end(self) -> None:
        if self._frozen and self.model.num_timesteps > self.until:  # this rollout reaches past the warm-up
            for p in self._frozen:
                p.requires_grad_(True)
            self._frozen = []

    def _on_step(self) -> bool:
        return True


class JointTrainer(Trainer):
    """``navgame train-joint`` (:class:`training.trainer.Trainer`, this side's hooks): the model is the joint
    adversary of ``init`` (or the run's checkpoint) on the mix's env, its evaluation before and after is
    :func:`training.distill.evaluate_student`'s."""

    command = "train-joint"
    config = JointPPOConfig
    config_help = "a TOML file of the settings (flags override it)"
    out_help = "the run directory (model.zip, config.json, checkpoints, tb)"
    tb_log_name = "joint"
    unused_fields = _UNUSED
    seed_table_title = (
        "held-out evaluation of each seed's model (the robots' capture rate against it; lower is stronger):"
    )

    def open_model(
        self, cfg: JointPPOConfig, out: Path, ckpt: Path | None, verbose: int = 0
    ) -> tuple[PPO, ConcatVecEnv]:
        """``cfg.init`` on the mix's env, or the checkpoint ``ckpt`` (:func:`training.runs.start_or_resume`
        found it) with its optimizer state."""
        fix = "give --init a joint model (navgame distill's DIR/model.zip)"
        if ckpt is None and not cfg.init:
            raise ConfigError(f"no model to start from: {fix}")
        src = ckpt if ckpt is not None else cfg.init
        probe = load_sb3_model(src, fix)
        meta = joint_of(probe)
        if meta is None:
            raise ValueError(f"{src}: not a joint adversary model; {fix}")
        env = make_env(cfg, meta["slots"], meta["action"])
        custom = {**ppo_settings(cfg, env.num_envs), "tensorboard_log": str(out / "tb"), "verbose": verbose}
        torch.set_num_threads(1)
        model = NavPPO.load(str(probe.navgame_file), env=env, device="cpu", custom_objects=custom)
        if ckpt is None:
            set_random_seed(cfg.seed)
            env.seed(cfg.seed)
            if cfg.log_std_init is not None:
                with torch.no_grad():
                    model.policy.log_std.fill_(float(cfg.log_std_init))
            model.num_timesteps = 0
        else:
            set_random_seed(cfg.seed + model.num_timesteps)
            env.seed(cfg.seed)
            env.skip_episodes(model.num_timesteps + cfg.n_worlds)
        return model, env

    def check(self, cfg: JointPPOConfig) -> None:
        """``init``, when given, is a joint adversary model (before any work; a resumed run may omit it)."""
        if cfg.init:
            fix = "give --init a joint model (navgame distill's DIR/model.zip)"
            if joint_of(load_sb3_model(cfg.init, fix)) is None:
                raise ValueError(f"{cfg.init}: not a joint adversary model; {fix}")

    def prepare(self, model: PPO, cfg: JointPPOConfig, fresh: bool) -> dict[str, Any] | None:
        """A fresh run evaluates the model it starts from (``eval_before``); the clock of ``total_wall_s``
        starts."""
        before = {"eval_before": evaluate_student(cfg.as_distill(), model)} if fresh else None
        self._t0 = time.perf_counter()
        return before

    def callbacks(self, cfg: JointPPOConfig, out: Path) -> list[BaseCallback]:
        return [CriticWarmup(cfg.critic_warmup)]

    def after_learn(
        self, model: PPO, cfg: JointPPOConfig, out: Path, env: Any, callbacks: list[BaseCallback]
    ) -> dict[str, Any]:
        """The evaluation after (``eval_after``) and the time from the start of learning to its end
        (``total_wall_s``)."""
        after = evaluate_student(cfg.as_distill(), model)
        return {"eval_after": after, "total_wall_s": round(time.perf_counter() - self._t0, 1)}

    def evaluated(self, cfg: JointPPOConfig, out: Path) -> bool:
        """Whether the run in ``out`` has its evaluation after (a seed stopped during it is finished again)."""
        return "eval_after" in RunFile(out, cfg).read()

    def evaluate(self, cfg: JointPPOConfig, out: Path, model_path: Path) -> dict[str, Any] | None:
        """Prints the evaluation after (``after_learn`` recorded it); records nothing more."""
        print(f"play it as ppo:{model_path}; the robots' capture rates against it (held-out starts):")
        print(json.dumps(RunFile(out, cfg).read().get("eval_after", {}), indent=1))
        return None

    def seed_counts(self, meta: dict[str, Any]) -> tuple[int, int]:
        """Captures and episodes of the evaluation after (rates of ``eval_episodes`` starts per cell)."""
        rates = meta.get("eval_after", {})
        eps = int(meta["config"]["eval_episodes"])
        return round(sum(float(r) * eps for r in rates.values())), eps * len(rates)


TRAINER = JointTrainer()
train = TRAINER.train
"""Improve ``cfg.init`` by PPO into ``out`` (module docstring; ``resume`` from its latest checkpoint); returns
the model."""

COMMAND = Command(
    help=commands.TRAIN_JOINT.help,
    add_arguments=TRAINER.add_arguments,
    run=TRAINER.run,
    interrupted=INTERRUPTED_OUTSIDE_LEARN,
    simulates=True,
)
