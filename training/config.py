"""Hyperparameters of a training run in one dataclass (CleanRL style), loadable from TOML.

``TrainConfig.from_toml(path)`` reads a flat TOML table (see ``training/configs/*.toml``); an unknown key, a
wrong type or a malformed file is an error that names the file and the key. Every run saves its config
(``DIR/config.json``) beside the model, so a run can be repeated and resumed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["TrainConfig", "ConfigError"]


class ConfigError(ValueError):
    """A config file that cannot be read, or a key or value that is not allowed."""


class ConfigIO:
    """Loading and saving shared by the training configs (:class:`TrainConfig`, the robot's config):
    unknown keys and wrong types are a :class:`ConfigError` naming the source. ``TOML_TABLE`` names the
    optional table a TOML file may nest its keys in; :meth:`_validate` adds a subclass's own checks."""

    TOML_TABLE = "train"

    @classmethod
    def field_names(cls) -> list[str]:
        """The allowed keys."""
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def _validate(cls, kw: dict[str, Any], source: str) -> None:
        """Extra checks of a subclass on the coerced values (default: none)."""

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "config") -> Any:
        """Build from a flat dict; unknown keys and wrong types are a :class:`ConfigError`."""
        if not isinstance(d, dict):
            raise ConfigError(f"{source}: expected a table of key = value, got {type(d).__name__}")
        names = cls.field_names()
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; allowed: {names}")
        base = cls()
        kw = {k: _coerce(k, v, getattr(base, k), source) for k, v in d.items()}
        cls._validate(kw, source)
        try:
            return cls(**{**dataclasses.asdict(base), **kw})  # type: ignore[call-overload]
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from exc

    @classmethod
    def from_toml(cls, path: str | Path) -> Any:
        """Read a TOML file: a flat table of fields, or one nested in a ``[TOML_TABLE]`` table."""
        return cls.from_dict(read_toml_table(path, cls.TOML_TABLE), source=str(path))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]


def read_toml_table(path: str | Path, table: str) -> dict[str, Any]:
    """The key = value pairs of a TOML file (those of its ``[table]`` if that is all it holds)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file {str(p)!r} not found")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {str(p)!r} is not valid TOML: {exc}") from exc
    if set(data) == {table} and isinstance(data[table], dict):
        data = data[table]
    return dict(data)


@dataclass
class TrainConfig(ConfigIO):
    """Everything that defines a PPO adversary run. Lengths are in timesteps = agent-steps (one obstacle of
    one world for one step), the unit SB3 counts in."""

    # --- the game
    scenario: str = "swarm4"
    """Scenario name (``navgame scenarios``)."""
    speed_ratio: float = 3.0
    """``v_robot_max / v_obstacle_max`` for training (without ``ratios``) and for evaluation."""
    ratios: list[float] | None = None
    """Curriculum: each world draws its ratio per episode from this list (``None``: ``speed_ratio`` only)."""
    horizon: int | None = None
    """Episode length in steps (``None``: the scenario's)."""
    reward_shaping: float = 1.0
    """Weight of the potential-based term ``phi_t - phi_{t-1}`` (0: off); see :mod:`navgame.envs.vec`."""
    collision_reward: float = 1.0
    """The obstacles' reward when the robot collides (capture is -1, timeout 0)."""
    # --- the run
    timesteps: int = 200_000
    """Total agent-steps; PPO stops at the first rollout boundary at or past it (see ``training.adversary``)."""
    seed: int = 0
    path: str = "native"
    """``native`` (:class:`navgame.envs.vec.ObstacleVecEnv`) or ``supersuit`` (PettingZoo env through SuperSuit)."""
    n_worlds: int = 16
    """Worlds simulated at once (native path) or env copies (SuperSuit path)."""
    # --- PPO
    n_steps: int = 128
    batch_size: int = 1024
    n_epochs: int = 5
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    activation: str = "tanh"
    """``tanh`` or ``relu``."""
    log_std_init: float = 0.0
    normalize: bool = False
    """VecNormalize of observations and rewards (its statistics are checkpointed beside the model). Off by
    default: observations are already scaled by rho0, and a model without it loads as ``ppo:PATH`` as is."""
    # --- bookkeeping
    checkpoint_every: int = 50_000
    """Save a checkpoint every this many timesteps (at rollout boundaries)."""
    eval_every: int = 100_000
    """Evaluate the deterministic policy as an adversary every this many timesteps (0: only at the end)."""
    eval_episodes: int = 100
    eval_seed: int = 1_000_000
    """Evaluation episodes use seeds ``eval_seed, eval_seed + 1, ...`` (disjoint from training seeds)."""

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Raise :class:`ConfigError` for values out of range."""
        checks = {
            "speed_ratio": self.speed_ratio > 0 and math.isfinite(self.speed_ratio),
            "timesteps": self.timesteps >= 1,
            "seed": self.seed >= 0,
            "path": self.path in ("native", "supersuit"),
            "n_worlds": self.n_worlds >= 1,
            "n_steps": self.n_steps >= 2,
            "batch_size": self.batch_size >= 2,
            "n_epochs": self.n_epochs >= 1,
            "learning_rate": self.learning_rate > 0,
            "gamma": 0 < self.gamma <= 1,
            "gae_lambda": 0 <= self.gae_lambda <= 1,
            "clip_range": self.clip_range > 0,
            "net_arch": len(self.net_arch) >= 1 and all(int(h) >= 1 for h in self.net_arch),
            "activation": self.activation in ("tanh", "relu"),
            "checkpoint_every": self.checkpoint_every >= 1,
            "eval_every": self.eval_every >= 0,
            "eval_episodes": self.eval_episodes >= 1,
            "horizon": self.horizon is None or self.horizon >= 1,
            "ratios": self.ratios is None
            or (len(self.ratios) >= 1 and all(r > 0 and math.isfinite(r) for r in self.ratios)),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(
                "config value(s) out of range: " + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
            )

    # ------------------------------------------------------------------ I/O
    @classmethod
    def from_json(cls, path: str | Path) -> TrainConfig:
        """Read the ``config`` entry of a run's ``config.json``."""
        p = Path(path)
        try:
            data = json.loads(p.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"no run config at {str(p)!r}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(
                f"run config {str(p)!r} is corrupt ({exc}); delete the run directory or start a new --out"
            ) from exc
        if not isinstance(data, dict) or "config" not in data:
            raise ConfigError(f"run config {str(p)!r} has no 'config' entry; it was not written by navgame")
        return cls.from_dict(data["config"], source=str(p))

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with ``changes`` (validated like a file)."""
        return TrainConfig.from_dict({**self.to_dict(), **changes}, source="overrides")


def _coerce(key: str, value: Any, default: Any, source: str) -> Any:
    """Check ``value`` against the type of the field's default (ints accepted for floats)."""
    if key == "ratios":
        if value is None:
            return None
        if isinstance(value, str):
            value = [float(x) for x in value.split(",") if x.strip()]
        if not isinstance(value, list) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in value
        ):
            raise ConfigError(f"{source}: ratios must be a list of numbers, got {value!r}")
        return [float(x) for x in value]
    if key == "horizon":
        if value is None:
            return None
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{source}: horizon must be an integer, got {value!r}")
        return value
    if key == "net_arch":
        if not isinstance(value, list) or not all(
            isinstance(x, int) and not isinstance(x, bool) for x in value
        ):
            raise ConfigError(f"{source}: net_arch must be a list of layer sizes, got {value!r}")
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be an integer, got {value!r}")
        return value
    if isinstance(default, float):
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ConfigError(f"{source}: {key} must be a number, got {value!r}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{source}: {key} must be a string, got {value!r}")
        return value
    return value
