"""One trainer for either side: :class:`Trainer` is the whole PPO run (flags, config layering, resume, the learn
loop, seed sets, the final table) and a side says only what differs, by overriding a few methods.

``navgame train-adversary`` (:class:`training.adversary.AdversaryTrainer`: the obstacles learn, the robot is
fixed) and ``navgame train-robot`` (:class:`baselines.train_robot.RobotTrainer`: the robot learns against a
scripted or learned mix) are two instances of it; ``navgame train-joint``
(:class:`training.joint_ppo.JointTrainer`: PPO on a distilled joint adversary, its model opened from the
distilled one by :meth:`Trainer.open_model`) is a third:

==========================  ==================================================================================
what a side defines         adversary / robot / joint adversary
==========================  ==================================================================================
``config``                  :class:`~training.adversary_config.TrainConfig` /
                            :class:`~baselines.robot_config.RobotTrainConfig` /
                            :class:`~training.joint_ppo.JointPPOConfig` (fields = flags = TOML keys)
:meth:`open_model`          a fresh PPO on :meth:`make_env`, or the checkpoint (the default) / the same / the
                            distilled model on the mix's env, or the checkpoint
:meth:`make_env`            ObstacleVecEnv (or SuperSuit's) / RobotVecEnv with the adversary mix / unused
:meth:`prepare`             a warm start by cloning a scripted adversary, the residual's base / the robot's
                            observation attributes, a clone of the navigation function or another robot / the
                            evaluation before (recorded in the run file)
:meth:`callbacks`           the periodic evaluation (``eval.csv``, ``best_model.zip``) / none / the critic
                            warm-up
:meth:`after_learn`         the final evaluation of the policy as an adversary / none / the evaluation after
:meth:`evaluate`            none / the robot x adversaries x ratios table (``eval.csv``) / prints it
:meth:`check`               the scenario / the scenarios, adversaries and ``init_model`` / ``init``, before
                            any work
:meth:`seed_counts`         a seed's captures and episodes, for the table across ``--seeds``
==========================  ==================================================================================

Everything else is here once: :meth:`Trainer.train` (fresh or resumed from the latest checkpoint; PPO from
:mod:`training.ppo`, the run file of :mod:`training.runs`), :meth:`Trainer.add_arguments` (a flag per config
field, :func:`training.config.add_field_flags`), :meth:`Trainer.config_from_args` (defaults < the run's saved
config with ``--resume`` < ``--config FILE`` < flags), :meth:`Trainer.train_seed` (one seed of a set, a local
call or a Ray task) and :meth:`Trainer.run` (the command).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any, ClassVar

from stable_baselines3.common.callbacks import BaseCallback

from navgame.cli import show_progress
from training import ppo, runs
from training.config import ConfigError, PPOConfig, add_field_flags, flag_changes
from training.runs import RunFile, latest_checkpoint, resume_command, says_how_to_resume, start_or_resume
from training.seeds import add_run_arguments, check_run_args, run_seed_set, seed_table

__all__ = ["Trainer"]


class Trainer:
    """A PPO trainer of one side of the game; subclasses set the class attributes and override the hooks."""

    command: ClassVar[str]
    """The ``navgame`` command (``train-adversary``): in recorded command lines and resume hints."""
    config: ClassVar[type[PPOConfig]]
    """The config dataclass: its fields are the flags and the TOML keys."""
    config_help: ClassVar[str] = "TOML file with the config's keys"
    out_help: ClassVar[str] = "run directory (model.zip, config.json, checkpoints, tb, eval.csv)"
    tb_log_name: ClassVar[str] = "ppo"
    resume_free: ClassVar[tuple[str, ...]] = ()
    """Keys a resumed run may change without ``--override`` besides the config's ``RESUME_FREE``."""
    seed_table_title: ClassVar[str] = "final evaluation of each seed's model:"
    unused_fields: ClassVar[tuple[str, ...]] = ()
    """Config fields this side does not use: no flag, not in the recorded command line."""

    # ------------------------------------------------------------------------------- what a side defines

    def make_env(self, cfg: Any, ckpt: Path | None) -> Any:
        """The training VecEnv (statistics that continue from ``ckpt``, if the side normalizes)."""
        raise NotImplementedError

    def seed_env(self, cfg: Any) -> bool:
        """Whether PPO seeds the env (navgame's VecEnvs; not SuperSuit's, seeded when built)."""
        return True

    def open_model(self, cfg: Any, out: Path, ckpt: Path | None, verbose: int) -> tuple[Any, Any]:
        """The model to train (fresh, or the checkpoint ``ckpt``) and its VecEnv: :meth:`make_env` and
        :func:`training.ppo.open_model` (a side whose model comes from elsewhere overrides this)."""
        env = self.make_env(cfg, ckpt)
        return ppo.open_model(cfg, env, out, ckpt, seed_env=self.seed_env(cfg), verbose=verbose), env

    def prepare(self, model: Any, cfg: Any, fresh: bool) -> dict[str, Any] | None:
        """Before learning: attributes saved with the model, warm starts of a ``fresh`` one; returns what to
        record in the run file before learning starts (default none)."""
        return None

    def callbacks(self, cfg: Any, out: Path) -> list[BaseCallback]:
        """Callbacks of the learn loop besides the core's checkpoints and outcome logging (default none)."""
        return []

    def after_learn(
        self, model: Any, cfg: Any, out: Path, env: Any, callbacks: list[BaseCallback]
    ) -> dict[str, Any]:
        """After learning, before the env closes: what to add to the run file (default nothing)."""
        return {}

    def evaluate(self, cfg: Any, out: Path, model_path: Path) -> dict[str, Any] | None:
        """The final evaluation of a trained model, recorded in the run file (default none: ``None``)."""
        return None

    def check(self, cfg: Any) -> None:
        """Everything a run needs, checked before any work (default: nothing)."""

    def seed_counts(self, meta: dict[str, Any]) -> tuple[int, int]:
        """A finished seed's ``(captures, episodes)`` from its ``config.json``, for the table across seeds."""
        raise NotImplementedError

    def changes(self, args: argparse.Namespace) -> dict[str, Any]:
        """The config fields the command line sets (:func:`training.config.flag_changes`)."""
        return flag_changes(args, self.config)

    # ------------------------------------------------------------------------------------- the run

    def train(
        self,
        cfg: Any,
        out: str | Path,
        resume: bool = False,
        progress: bool = False,
        command: str | None = None,
        verbose: int = 0,
    ) -> Any:
        """Train (or resume, from the latest checkpoint in ``out``) as ``cfg`` says; writes the run files into
        ``out`` (checkpoints at rollout boundaries every ``checkpoint_every`` timesteps, ``model.zip``,
        ``config.json``, ``tb/``); returns the model."""
        out = Path(out)
        ckpt = start_or_resume(out, resume)
        model, env = self.open_model(cfg, out, ckpt, verbose)
        before = self.prepare(model, cfg, fresh=ckpt is None)
        run_file = RunFile(out, cfg)
        if before:
            run_file.write(**before)
        run_file.start(command, model.num_timesteps, env.num_envs)
        cbs = self.callbacks(cfg, out)
        wall = ppo.learn(model, cfg, out, cbs, progress=progress, tb_log_name=self.tb_log_name)
        extra = self.after_learn(model, cfg, out, env, cbs)
        run_file.finish(model.num_timesteps, wall, **extra)
        env.close()
        return model

    def train_and_evaluate(
        self, cfg: Any, out: Path, resume: bool, progress: bool, command: str | None, verbose: int
    ) -> Path:
        """:meth:`train`, then :meth:`evaluate` (recorded in ``config.json``); returns ``out/model.zip``."""
        self.train(cfg, out, resume=resume, progress=progress, command=command, verbose=verbose)
        model_path = out / "model.zip"
        meta = json.loads((out / "config.json").read_text())
        print(f"{meta['final_timesteps']} timesteps in {meta['train_wall_s']} s of training -> {model_path}")
        extra = self.evaluate(cfg, out, model_path)
        if extra is not None:
            RunFile(out, cfg).write(**extra)
        return model_path

    def evaluated(self, cfg: Any, out: Path) -> bool:
        """Whether the run in ``out`` has its final evaluation (:meth:`evaluate`; always, for a side without
        one)."""
        return True

    def train_seed(self, cfg_dict: dict[str, Any], out: str, command: str) -> str:
        """One seed of a set (a local call or a Ray task): trains, resumes or evaluates ``out`` as far as it
        is not done; returns the model path."""
        outp = Path(out)
        cfg = self.config.from_dict(cfg_dict)
        if not (outp / "model.zip").exists() or not self.evaluated(cfg, outp):
            resume = latest_checkpoint(outp) is not None
            self.train_and_evaluate(cfg, outp, resume, False, command, 0)
        return str(outp / "model.zip")

    # ------------------------------------------------------------------------------------- the command

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        """``--out``, ``--config``, one flag per config field (its docstring the help; lists comma-separated,
        ``none`` for an optional one) and the run arguments (``--resume``, ``--seeds``, ...)."""
        p.add_argument("--out", required=True, help=self.out_help)
        p.add_argument("--config", default=None, help=self.config_help)
        add_field_flags(p, self.config, skip=self.unused_fields)
        add_run_arguments(p)

    def config_from_args(self, args: argparse.Namespace) -> Any:
        """defaults < the run's saved config (with ``--resume``) < ``--config FILE`` < explicit flags."""
        return self.config.for_run(
            args.out,
            args.resume,
            args.config,
            self.changes(args),
            getattr(args, "override", False),
            free=self.resume_free,
        )

    def command_line(self, args: argparse.Namespace) -> str:
        """The canonical command that reruns ``args`` (with ``--resume`` / ``--override`` when given)."""
        fields = [f for f in self.config.field_names() if f not in self.unused_fields]
        return runs.command_line(self.command, args, ("config", *fields))

    def run(self, args: argparse.Namespace) -> int:
        """The command: everything is checked (config, resume, :meth:`check`, ``--seeds``) before any work;
        Ctrl-C or SIGTERM keeps a checkpoint and says how to resume."""
        try:
            cfg = self.config_from_args(args)
        except ConfigError as exc:
            raise ValueError(str(exc)) from exc
        self.check(cfg)
        seeds = check_run_args(args)
        if not seeds:
            with says_how_to_resume(f"resume with: {resume_command(self.command, args.out)}"):
                self.train_and_evaluate(
                    cfg,
                    Path(args.out),
                    args.resume,
                    show_progress(args),
                    self.command_line(args),
                    args.verbose,
                )
            return 0
        done = run_seed_set(self.train_seed, cfg, args, seeds, self.command_line, free=self.resume_free)
        counts = {
            sd: self.seed_counts(json.loads((Path(done[sd]).parent / "config.json").read_text()))
            for sd in seeds
        }
        print(self.seed_table_title)
        print("\n".join(seed_table(counts)))
        return 0
