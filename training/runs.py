"""A training run's directory: its checkpoints, its ``config.json`` and the shipping of its model.

==========================  ==================================================================================
in ``DIR``                  what it is
==========================  ==================================================================================
``model.zip``               the final model
``config.json``             the config, the command and its history (one entry per start or ``--resume``),
                            package versions (:func:`navgame.provenance.versions`), the benchmark version,
                            rollout size, timesteps, training wall time, the trainer's evaluation
``checkpoints/``            ``rl_model_<T>_steps.zip`` (+ ``rl_model_vecnormalize_<T>_steps.pkl``), saved at
                            rollout boundaries
==========================  ==================================================================================

A shipped model is a copy of a run's model with a ``NAME.json`` beside it (:func:`ship_model`): the command
that made it, its evaluation, the versions; :mod:`navgame.policies.learned` reads that file to explain a model
that does not fit a scenario.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import shlex
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO

from navgame import provenance
from training.config import PPOConfig

__all__ = [
    "CHECKPOINT_PREFIX",
    "checkpoint_path",
    "vecnormalize_path",
    "latest_checkpoint",
    "start_or_resume",
    "planned_timesteps",
    "RunFile",
    "ship_model",
    "compact_model",
    "command_line",
    "resume_command",
    "says_how_to_resume",
    "INTERRUPTED_OUTSIDE_LEARN",
]

INTERRUPTED_OUTSIDE_LEARN = (
    "interrupted outside the learn loop (nothing unsaved was lost); rerun the command, with --resume if --out "
    "holds checkpoints"
)
"""What a trainer says on a Ctrl-C that did not stop training (there, the checkpoint kept is named)."""

CHECKPOINT_PREFIX = "rl_model"
"""SB3's ``CheckpointCallback`` name prefix of the checkpoint files."""

_CKPT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def checkpoint_path(out: str | Path, timesteps: int) -> Path:
    """The checkpoint of ``out`` at ``timesteps``."""
    return Path(out) / "checkpoints" / f"{CHECKPOINT_PREFIX}_{int(timesteps)}_steps.zip"


def vecnormalize_path(checkpoint: Path) -> Path:
    """The VecNormalize statistics saved with ``checkpoint``."""
    m = _CKPT_RE.match(checkpoint.name)
    if m is None:
        raise ValueError(f"{checkpoint.name!r} is not a checkpoint ({CHECKPOINT_PREFIX}_<T>_steps.zip)")
    return checkpoint.parent / f"{CHECKPOINT_PREFIX}_vecnormalize_{m.group(1)}_steps.pkl"


def latest_checkpoint(out: str | Path) -> Path | None:
    """The checkpoint with the most timesteps in ``out/checkpoints`` (``None`` if there is none)."""
    d = Path(out) / "checkpoints"
    if not d.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _CKPT_RE.match(p.name))]
    return max(found)[1] if found else None


def start_or_resume(out: Path, resume: bool) -> Path | None:
    """The checkpoint to resume from (``None``: a fresh run), after checking ``resume`` against what ``out``
    holds; creates ``out``."""
    ckpt = latest_checkpoint(out)
    if resume and ckpt is None:
        raise FileNotFoundError(
            f"--resume: no checkpoint in {str(out / 'checkpoints')!r} (looked for {CHECKPOINT_PREFIX}_<T>_steps.zip); "
            "run without --resume to start a new run there"
        )
    if not resume and ckpt is not None:
        raise ValueError(
            f"{str(out)!r} already holds checkpoints of a run; pass --resume to continue it or choose another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    return ckpt


def planned_timesteps(cfg: PPOConfig, num_envs: int) -> int:
    """The timesteps a run of ``cfg`` does: ``cfg.timesteps`` rounded up to whole rollouts of
    ``n_steps * num_envs`` (PPO stops at the first rollout boundary at or past ``cfg.timesteps``)."""
    rollout = cfg.n_steps * num_envs
    return math.ceil(cfg.timesteps / rollout) * rollout


class RunFile:
    """A run's ``config.json``: written atomically, merged on each write, always with the config, the
    package versions and the benchmark version. ``history`` has one entry per start of the run."""

    def __init__(self, out: Path, cfg: PPOConfig) -> None:
        self.path = Path(out) / "config.json"
        self.cfg = cfg
        self.history: list[dict[str, Any]] = list(self.read().get("history", []))

    def read(self) -> dict[str, Any]:
        """What the file holds now ({} if it is missing or unreadable)."""
        try:
            data = json.loads(self.path.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            return {}
        return data if isinstance(data, dict) else {}

    def write(self, **extra: Any) -> None:
        """Merge ``extra`` (and the config, the history, the versions) into the file."""
        data = self.read()
        data.update(
            {
                "config": self.cfg.to_dict(),
                "history": self.history,
                "versions": provenance.versions(),
                "benchmark_version": provenance.BENCHMARK_VERSION,
                **extra,
            }
        )
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
        tmp.replace(self.path)

    def start(self, command: str | None, timesteps: int, num_envs: int) -> None:
        """Record a start (fresh, or resumed at ``timesteps``) of the run by ``command`` on ``num_envs``
        environment slots, with the rollout size and the planned timesteps; a resumed start whose config
        differs from the saved one (a larger budget, or ``--override``) records the ``changed`` keys as
        ``[old, new]``."""
        entry: dict[str, Any] = {
            "command": command or "train()",
            "start_timesteps": int(timesteps),
            "time": time.ctime(),
        }
        saved = self.read().get("config")
        if isinstance(saved, dict):
            new = self.cfg.to_dict()
            changed = {k: [saved.get(k), v] for k, v in new.items() if saved.get(k) != v}
            if changed:
                entry["changed"] = changed
        self.history.append(entry)
        self.write(
            command=self.history[0]["command"],
            num_envs=int(num_envs),
            rollout_timesteps=self.cfg.n_steps * int(num_envs),
            planned_timesteps=planned_timesteps(self.cfg, int(num_envs)),
        )

    def finish(self, timesteps: int, wall_s: float, **extra: Any) -> None:
        """Record the end of this start: the final timestep count and the training wall time."""
        self.history[-1]["train_wall_s"] = round(wall_s, 1)
        total = sum(float(h.get("train_wall_s", 0.0)) for h in self.history)
        self.write(final_timesteps=int(timesteps), train_wall_s=round(total, 1), **extra)


def compact_model(src: Path, dest: Path) -> None:
    """Write the SB3 PPO model ``src`` to ``dest`` with a fresh optimizer state instead of Adam's moments: the
    policy, its spaces and the attributes navgame stores in the zip are unchanged (the same actions), the file
    is about a third of the size. Resuming training from a shipped model restarts Adam's moments."""

    model = PPO.load(src, device="cpu")
    pol = model.policy
    lr = pol.optimizer.param_groups[0]["lr"]
    kwargs = {"lr": lr, **pol.optimizer_kwargs}
    pol.optimizer = pol.optimizer_class(pol.parameters(), **kwargs)
    tmp = dest.with_name(f".{dest.stem}.tmp.zip")
    model.save(tmp)
    os.replace(tmp, dest)


def ship_model(src: Path, dest: Path, card: dict[str, Any]) -> dict[str, Any]:
    """Copy the model ``src`` to ``dest`` (a ``.zip``, compacted: :func:`compact_model`) and write ``card`` beside it as ``dest.json``, with the
    model's file name and size and the benchmark version added; returns the card as written."""
    if not src.is_file():
        raise FileNotFoundError(f"no model at {str(src)!r}")
    dest.parent.mkdir(parents=True, exist_ok=True)
    compact_model(src, dest)
    full = {
        "model": dest.name,
        "size_bytes": dest.stat().st_size,
        **card,
        "benchmark_version": provenance.BENCHMARK_VERSION,
    }
    dest.with_suffix(".json").write_text(json.dumps(full, indent=2) + "\n")
    return full


def command_line(prog: str, args: argparse.Namespace, flags: Sequence[str]) -> str:
    """The command ``navgame PROG`` with the given ``flags`` of ``args`` (those set), ``--out`` and, when given,
    ``--resume`` and ``--override``: what a run's history records."""
    parts = [f"navgame {prog}"]
    for flag in flags:
        v = getattr(args, flag, None)
        if v is True:  # a switch (store_true), or a boolean field given as --X
            parts.append(f"--{flag.replace('_', '-')}")
        elif v is False:  # a boolean field given as --no-X (fields default to None: False was given)
            parts.append(f"--no-{flag.replace('_', '-')}")
        elif v is not None:
            parts.append(f"--{flag.replace('_', '-')} {shlex.quote(str(v))}")
    parts.append(f"--out {shlex.quote(str(args.out))}")
    parts += [f"--{f}" for f in ("resume", "override") if getattr(args, f, False)]
    return " ".join(parts)


def resume_command(prog: str, out: str | Path) -> str:
    """The command that resumes the run in ``out`` with its own config."""
    return f"navgame {prog} --out {shlex.quote(str(out))} --resume"


@contextlib.contextmanager
def says_how_to_resume(how: str) -> Iterator[None]:
    """A ``KeyboardInterrupt`` with a message (:class:`training.ppo.TrainingInterrupted`: what was kept) raised
    in the block gets ``how`` appended, e.g. ``resume with: navgame train-robot --out DIR --resume``."""
    try:
        yield
    except KeyboardInterrupt as exc:
        if not str(exc):
            raise
        raise KeyboardInterrupt(f"{exc}; {how}") from None
