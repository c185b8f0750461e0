"""The hyperparameters shared by both trainers (:class:`PPOConfig`) and how a config is read and layered.

A trainer's config is one dataclass (CleanRL style) that extends :class:`PPOConfig` with its own game settings:
:class:`training.adversary_config.TrainConfig` and :class:`baselines.robot_config.RobotTrainConfig`. Every field has a
docstring; every run saves its config (``DIR/config.json``) beside the model, so a run can be repeated and
resumed.

Loading (:class:`ConfigIO`): ``from_toml(path)`` reads a flat TOML table (see ``training/configs/*.toml``), or
one nested in the config's ``[TOML_TABLE]``; ``from_json`` reads a run's ``config.json``; ``layered`` builds
the config of a command line: defaults < the run's saved config (with ``--resume``) < ``--config FILE`` <
explicit flags; ``for_run`` adds the resume check: a resumed run keeps its config (only the keys of
``RESUME_FREE``, such as the total timesteps, may change) unless the command says ``--override``. An unknown key, a wrong type, a value out of range or a malformed file is a
:class:`ConfigError` that names the file and the key.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import math
import textwrap
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Self

from navgame.compat import RENAMED

__all__ = [
    "ConfigError",
    "ConfigIO",
    "PPOConfig",
    "read_toml_table",
    "config_diff",
    "settings_differ",
    "add_field_flags",
    "field_docs",
    "flag_changes",
    "FormerFlag",
]


class ConfigError(ValueError):
    """A config file that cannot be read, or a key or value that is not allowed."""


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


class ConfigIO:
    """Loading, saving and layering of a config dataclass: unknown keys and wrong types are a
    :class:`ConfigError` naming the source. ``TOML_TABLE`` names the optional table a TOML file may nest its
    keys in; :meth:`check_types` adds a subclass's own type checks."""

    TOML_TABLE = "train"
    RESUME_FREE: tuple[str, ...] = ("timesteps", "checkpoint_every")
    """The keys a resumed run may change without ``--override`` (its budget and bookkeeping)."""
    FORMER_DEFAULTS: dict[str, Any] = {}
    """Keys added after runs were saved whose default differs from what those runs did: the value a saved
    ``config.json`` without the key stands for (:meth:`from_json`)."""

    @classmethod
    def field_names(cls) -> list[str]:
        """The allowed keys."""
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    @classmethod
    def check_types(cls, kw: dict[str, Any], source: str) -> None:
        """Extra checks of a subclass on the coerced values (default: none)."""

    @classmethod
    def current_keys(cls, d: dict[str, Any], source: str, warn: bool = True) -> dict[str, Any]:
        """``d`` with the keys that were renamed (:data:`navgame.compat.RENAMED`, e.g. ``ratios`` ->
        ``speed_ratios``) under their names now; with ``warn`` (a file a person wrote, not a run's saved
        config) a FutureWarning names each; a key given under both names is a :class:`ConfigError`."""
        names = set(cls.field_names())
        out = dict(d)
        for old, new in RENAMED.items():
            if old not in out or new not in names:
                continue
            if new in out:
                raise ConfigError(f"{source}: {old!r} is the former name of {new!r}; keep {new!r} only")
            if warn:
                warnings.warn(f"{source}: key {old!r} is now {new!r}; rename it", FutureWarning, stacklevel=3)
            out[new] = out.pop(old)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "config", warn: bool = True) -> Self:
        """Build from a flat dict; unknown keys and wrong types are a :class:`ConfigError` (renamed keys read
        under their former names too: :meth:`current_keys`)."""
        if not isinstance(d, dict):
            raise ConfigError(f"{source}: expected a table of key = value, got {type(d).__name__}")
        d = cls.current_keys(d, source, warn)
        names = cls.field_names()
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {unknown}; allowed: {names}")
        base = cls()
        kw = {k: _coerce(k, v, getattr(base, k), source) for k, v in d.items()}
        cls.check_types(kw, source)
        try:
            return cls(**{**dataclasses.asdict(base), **kw})  # type: ignore[call-overload]
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from exc

    @classmethod
    def from_toml(cls, path: str | Path) -> Self:
        """Read a TOML file: a flat table of fields, or one nested in a ``[TOML_TABLE]`` table."""
        return cls.from_dict(read_toml_table(path, cls.TOML_TABLE), source=str(path))

    @classmethod
    def from_json(cls, path: str | Path) -> Self:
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
        saved = data["config"]
        if isinstance(saved, dict):
            saved = {**cls.FORMER_DEFAULTS, **saved}
        return cls.from_dict(saved, source=str(p), warn=False)

    @classmethod
    def layered(cls, out: str | Path, resume: bool, config_file: str | None, changes: dict[str, Any]) -> Self:
        """defaults < the run's saved ``out/config.json`` (with ``resume``) < ``config_file`` < ``changes``."""
        d: dict[str, Any] = {}
        saved = Path(out) / "config.json"
        if resume and saved.exists():
            d.update(cls.from_json(saved).to_dict())
        if config_file:
            table = cls.current_keys(read_toml_table(config_file, cls.TOML_TABLE), config_file)
            cls.from_dict(table, source=config_file)  # errors name the file
            d.update(table)
        return cls.from_dict({**d, **changes}, source=config_file or "command line")

    @classmethod
    def for_run(
        cls,
        out: str | Path,
        resume: bool,
        config_file: str | None,
        changes: dict[str, Any],
        override: bool = False,
        free: tuple[str, ...] = (),
    ) -> Self:
        """:meth:`layered`, and with ``resume`` a :class:`ConfigError` naming every key (beyond
        ``RESUME_FREE`` and ``free``) whose value differs from the run's saved config, unless ``override``."""
        cfg = cls.layered(out, resume, config_file, changes)
        saved = Path(out) / "config.json"
        if not resume or not saved.exists():
            return cfg
        differs = settings_differ(cls.from_json(saved), cfg, skip=(*cls.RESUME_FREE, *free))
        if differs and not override:
            raise ConfigError(
                f"--resume: the run in {str(out)!r} was trained with {differs}; resume without changing them, "
                "or add --override to apply them (recorded in the run's history)"
            )
        return cfg

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def replace(self, **changes: Any) -> Self:
        """A copy with ``changes`` (validated like a file)."""
        return type(self).from_dict({**self.to_dict(), **changes}, source="overrides")


@dataclass
class PPOConfig(ConfigIO):
    """The settings every PPO run has: the game it trains in, its length, PPO's hyperparameters and the
    checkpoints. A trainer's config extends it (and may change a default by declaring the field again).
    Lengths are in timesteps, the unit SB3 counts in (one agent for one step)."""

    # --- the game
    scenario: str = "swarm4"
    """Scenario name (``navgame scenarios``)."""
    speed_ratio: float = 3.0
    """``v_robot_max / v_obstacle_max`` (without ``speed_ratios``) and of the evaluation."""
    speed_ratios: list[float] | None = None
    """Curriculum: each world draws its ratio per episode from this list (``None``: ``speed_ratio`` only;
    formerly ``ratios``)."""
    horizon: int | None = None
    """Episode length in steps (``None``: the scenario's)."""
    # --- the run
    timesteps: int = 200_000
    """Total timesteps; PPO stops at the first rollout boundary at or past it."""
    seed: int = 0
    """Seed of PPO and of the episode starts."""
    n_worlds: int = 16
    """Worlds simulated at once."""
    # --- PPO (Stable-Baselines3's names and meanings)
    n_steps: int = 128
    """Steps per environment slot in one rollout; a rollout is ``n_steps * num_envs`` timesteps."""
    batch_size: int = 1024
    """Minibatch size (at most one rollout)."""
    n_epochs: int = 5
    """Passes over each rollout."""
    learning_rate: float = 3e-4
    """Adam step size."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE's bias-variance trade-off."""
    clip_range: float = 0.2
    """PPO's clipping of the probability ratio."""
    ent_coef: float = 0.0
    """Weight of the entropy bonus."""
    vf_coef: float = 0.5
    """Weight of the value loss."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    net_arch: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden layer sizes of the policy and of the value network."""
    shared_trunk: bool = False
    """The policy and the value share their hidden layers (``net_arch``: one MLP, two linear heads) instead
    of one MLP each: about half the update's arithmetic."""
    activation: str = "relu"
    """``relu`` or ``tanh`` (SB3's default; several times slower here, where torch's tanh is not vectorised:
    ``docs/performance.md``)."""
    log_std_init: float | None = None
    """Initial log standard deviation of the Gaussian policy (``None``: the trainer's default,
    :meth:`initial_log_std`)."""
    # --- bookkeeping
    checkpoint_every: int = 10_000
    """Save a checkpoint every this many timesteps (at rollout boundaries); Ctrl-C and SIGTERM save one at
    the interruption as well, so this bounds only what a hard kill loses."""

    def __post_init__(self) -> None:
        bad = [k for k, ok in self.checks().items() if not ok]
        if bad:
            raise ConfigError(
                "config value(s) out of range: " + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
            )

    def checks(self) -> dict[str, bool]:
        """Field name -> whether its value is in range (a subclass adds its own fields')."""
        return {
            "speed_ratio": self.speed_ratio > 0 and math.isfinite(self.speed_ratio),
            "speed_ratios": self.speed_ratios is None
            or (len(self.speed_ratios) >= 1 and all(r > 0 and math.isfinite(r) for r in self.speed_ratios)),
            "horizon": self.horizon is None or self.horizon >= 1,
            "timesteps": self.timesteps >= 1,
            "seed": self.seed >= 0,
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
        }

    def initial_log_std(self) -> float:
        """``log_std_init``, or the trainer's default when it is not set (here 0.0)."""
        return 0.0 if self.log_std_init is None else float(self.log_std_init)

    def extra_policy_kwargs(self) -> dict[str, Any]:
        """SB3 ``policy_kwargs`` a trainer adds to the MLP's (here none)."""
        return {}

    def scenario_overrides(self) -> dict[str, Any]:
        """The scenario overrides of the training game (the horizon, if set)."""
        return {"horizon": self.horizon} if self.horizon is not None else {}


def config_diff(old: ConfigIO, new: ConfigIO, skip: tuple[str, ...] = ()) -> dict[str, tuple[Any, Any]]:
    """Key -> (old value, new value) for every key (not in ``skip``) whose value differs."""
    a, b = old.to_dict(), new.to_dict()
    return {k: (a.get(k), b[k]) for k in b if k not in skip and a.get(k) != b[k]}


def settings_differ(old: ConfigIO, new: ConfigIO, skip: tuple[str, ...] = ()) -> str:
    """``"a=1, b=2, this command asks for a=3, b=4"``: the keys (not in ``skip``) whose values differ, as a run
    saved with ``old`` and a command asking for ``new`` see them; empty if none do."""
    diff = config_diff(old, new, skip)
    if not diff:
        return ""
    was = ", ".join(f"{k}={a!r}" for k, (a, _) in diff.items())
    now = ", ".join(f"{k}={b!r}" for k, (_, b) in diff.items())
    return f"{was}, this command asks for {now}"


def split_specs(text: str) -> list[str]:
    """``"swarm:nu1=3,nu2=5,blocker"`` -> ``["swarm:nu1=3,nu2=5", "blocker"]``: a comma-separated list of specs
    (a part with ``=`` and no ``:`` is an option of the spec before it)."""
    out: list[str] = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        if out and "=" in part and ":" not in part:
            out[-1] += "," + part
        else:
            out.append(part)
    return out


def _coerce(key: str, value: Any, default: Any, source: str) -> Any:
    """Check ``value`` against the type of the field's default (ints accepted for floats)."""
    if key in ("robot", "imitate", "base"):
        if value is not None and not isinstance(value, str):
            raise ConfigError(f"{source}: {key} must be a spec string, got {value!r}")
        return value
    if key in ("speed_ratios", "ratio_range", "eval_speed_ratios"):
        if value is None:
            return None
        if isinstance(value, str):
            value = [float(x) for x in value.split(",") if x.strip()]
        if not isinstance(value, list) or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in value
        ):
            raise ConfigError(f"{source}: {key} must be a list of numbers, got {value!r}")
        return [float(x) for x in value]
    if key == "log_std_init":
        if value is None:
            return None
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ConfigError(f"{source}: log_std_init must be a number, got {value!r}")
        return float(value)
    if key == "horizon":
        if value is None:
            return None
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{source}: horizon must be an integer, got {value!r}")
        return value
    if key == "net_arch":
        if isinstance(value, str):
            try:
                value = [int(x) for x in value.split(",") if x.strip()]
            except ValueError:
                raise ConfigError(
                    f"{source}: net_arch must be a list of layer sizes, got {value!r}"
                ) from None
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


def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass and its bases (the string literal after a field), by name."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for a, b in zip(body, body[1:]):
            if (
                isinstance(a, ast.AnnAssign)
                and isinstance(a.target, ast.Name)
                and isinstance(b, ast.Expr)
                and isinstance(b.value, ast.Constant)
                and isinstance(b.value.value, str)
            ):
                out[a.target.id] = " ".join(b.value.value.split())
    return out


def add_field_flags(
    p: Any, cls: type[ConfigIO], helps: dict[str, str] | None = None, skip: tuple[str, ...] = ()
) -> None:
    """One ``--flag`` per field of the config dataclass ``cls`` (but ``skip``), its help the field's
    ``metadata["help"]`` or ``helps[name]``: the flags are declared once, by the fields. A flag not given is
    ``None`` (:func:`flag_changes`); lists are given comma-separated; values are checked by the config. A field
    without either is helped by its attribute docstring (the string below it in the class body)."""
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in skip:
            continue
        factory: Any = f.default_factory
        default = f.default if f.default is not dataclasses.MISSING else factory()
        flag = "--" + f.name.replace("_", "-")
        text = (helps or {}).get(f.name) or f.metadata.get("help", "") or docs.get(f.name, "")
        help_ = f"{text} (default {default!r})".strip()
        kind = str(f.type)
        if "bool" in kind:
            p.add_argument(flag, dest=f.name, default=None, action=argparse.BooleanOptionalAction, help=help_)
        elif "list" in kind:
            p.add_argument(flag, dest=f.name, default=None, metavar="A,B", help=help_)
        elif "int" in kind or "float" in kind:
            num: Any = int if "int" in kind else float
            p.add_argument(flag, dest=f.name, default=None, type=_number(num, "None" in kind), help=help_)
        else:
            p.add_argument(flag, dest=f.name, default=None, help=help_)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for old, new in RENAMED.items():  # former names of flags: hidden, they warn and set the new one
        if new in names and new not in skip:
            p.add_argument(
                "--" + old.replace("_", "-"),
                dest=new,
                default=None,
                action=FormerFlag,
                help=argparse.SUPPRESS,
            )


class FormerFlag(argparse.Action):
    """A flag's former name (:data:`navgame.compat.RENAMED`): stores the value under the new name and warns."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: str | None = None) -> None:
        new = "--" + self.dest.replace("_", "-")
        warnings.warn(f"{option_string} is now {new}; rename it", FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, values)


def _number(kind: Any, optional: bool) -> Any:
    """An argparse type: ``kind`` (int or float), or for an optional field also ``none`` (kept as the word, which
    the config reads as None)."""

    def parse(text: str) -> Any:
        if optional and text.strip().lower() == "none":
            return "none"
        return kind(text)

    parse.__name__ = kind.__name__  # argparse names the type in its error message
    return parse


def flag_changes(args: Any, cls: type[ConfigIO]) -> dict[str, Any]:
    """The fields of ``cls`` that the command line set (:func:`add_field_flags`), in the config's types: the
    word ``none`` for a field that may be None, a comma-separated list of specs (:func:`split_specs`) for a
    list of strings; numbers are the config's to read."""
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    out: dict[str, Any] = {}
    for name in cls.field_names():
        v = getattr(args, name, None)
        if v is None:
            continue
        if isinstance(v, str) and v.strip().lower() == "none" and "None" in types[name]:
            v = None
        elif isinstance(v, str) and types[name].startswith("list[str]"):
            v = split_specs(v)
        out[name] = v
    return out
