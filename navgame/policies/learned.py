"""Learned policies: SB3 models saved as ``.zip``, found from any working directory, loaded with errors
that say what is wrong, and run as obstacle policies (``ppo:PATH``).

A model ``DIR/model.zip`` may have a provenance file beside it (``DIR/model.json`` or the training run's
``config.json``): when the model's observation shape does not fit the scenario, the error names what the
model was trained for.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.policies.adversaries import Adversary
from navgame.sim import BatchSim
from navgame.sim.observations import obstacle_obs_dim, obstacle_observations

__all__ = [
    "PolicyAdversary",
    "load_ppo_adversary",
    "load_sb3_model",
    "resolve_model_path",
    "provenance",
    "check_obs_dim",
    "obstacles_from_size",
]

FloatArray = NDArray[np.float64]

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
"""The directory holding the ``navgame``, ``training`` and ``baselines`` packages (shipped models)."""


def resolve_model_path(path: str | Path, fix: str) -> Path:
    """The ``.zip`` model file for ``path``: as given (``.zip`` may be left off), else relative to
    :data:`PACKAGE_ROOT`, so shipped models such as ``training/models/ppo_swarm4_r3.zip`` load from any working
    directory. FileNotFoundError with ``fix``."""
    f = Path(path)
    cands = [f, f.with_name(f.name + ".zip")]
    if not f.is_absolute():
        cands += [PACKAGE_ROOT / c for c in list(cands)]
    for cand in cands:
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"no PPO model at {str(path)!r}; {fix}")


def provenance(model_file: Path) -> dict[str, Any]:
    """The model's provenance json (``NAME.json`` beside ``NAME.zip``, else the run's ``config.json``), or {}."""
    for cand in (model_file.with_suffix(".json"), model_file.parent / "config.json"):
        if cand.is_file():
            try:
                data = json.loads(cand.read_text())
            except (OSError, ValueError):
                continue
            if isinstance(data, dict):
                return data
    return {}


def _trained_for(model_file: Path | None, obstacles: int | None) -> str:
    """`` was trained for scenario 'X' with m obstacles`` from the model's provenance and its observation size."""
    meta = provenance(model_file) if model_file is not None else {}
    cfg = meta.get("config", meta)
    scen = cfg.get("scenario") if isinstance(cfg, dict) else None
    with_m = f" with {obstacles} obstacles" if obstacles is not None else ""
    if scen:
        return f" was trained for scenario {scen!r}{with_m}"
    return f" was trained{with_m or ' for another scenario'}"


def load_sb3_model(path: str | Path, fix: str) -> Any:
    """Load an SB3 PPO ``.zip`` on the CPU; a missing or corrupt file is an error naming the file and ``fix``."""
    from stable_baselines3 import PPO  # torch and SB3 load only when a learned policy is used

    f = resolve_model_path(path, fix)
    if not zipfile.is_zipfile(f):
        raise ValueError(
            f"model file {str(f)!r} is not an SB3 model (not a zip archive: corrupt or truncated); {fix}"
        )
    try:
        model = PPO.load(str(f), device="cpu")
    except Exception as exc:  # noqa: BLE001 - SB3 raises many kinds on a damaged archive
        raise ValueError(
            f"model file {str(f)!r} could not be loaded ({type(exc).__name__}: {exc}); {fix}"
        ) from exc
    setattr(model, "navgame_file", f)  # noqa: B010 - where the model came from, for error messages
    return model


def check_obs_dim(
    model: Any,
    expected: int,
    what: str,
    obstacles: Callable[[int], int | None] | None = None,
    fix: str = "use a model trained on this scenario",
) -> None:
    """A ``ValueError`` when the model's observation size is not ``expected``, naming what the model was
    trained for: the scenario (from its ``.json`` or its run's ``config.json``) and the number of obstacles
    (``obstacles(size)``: the obstacle count an observation of that size means, ``None`` if none)."""
    shape = getattr(getattr(model, "observation_space", None), "shape", None)
    if shape is None or tuple(shape) == (expected,):
        return
    f = getattr(model, "navgame_file", None)
    m = obstacles(int(shape[0])) if obstacles is not None and len(shape) == 1 else None
    trained = _trained_for(f if isinstance(f, Path) else None, m)
    raise ValueError(
        f"model {str(f) if f else ''!r}{trained} (it observes {shape[0]} numbers), but {what} gives {expected}; "
        f"{fix}"
    )


def obstacles_from_size(size: int, n: int, fixed: int, per_obstacle: int) -> int | None:
    """The obstacle count ``m`` with ``size == fixed + per_obstacle * m`` (``None`` if there is none)."""
    m, rest = divmod(size - fixed, per_obstacle)
    return m if rest == 0 and m >= 1 else None


_ADV_FIX = (
    "train one with `navgame train-adversary --out DIR` and pass 'ppo:DIR/model.zip', or use the shipped "
    "'ppo:training/models/ppo_swarm4_r3.zip'"
)


class PolicyAdversary(Adversary):
    """Runs a policy shared by all obstacles on :func:`navgame.sim.observations.obstacle_observations`.

    ``policy`` is an SB3 model (anything with ``predict(obs, deterministic=True)``) or a callable mapping
    observations (N, obs_dim) to actions (N, n) in [-1, 1]; actions are scaled by ``v_obstacle_max``.
    """

    name = "policy"

    def __init__(self, policy: Any, deterministic: bool = True, name: str = "policy") -> None:
        self.policy = policy
        self.deterministic = deterministic
        self.name = name

    def reset(self, sim: BatchSim) -> None:
        """Check at the episode's start that the model observes what this scenario gives."""
        self._check(sim)

    def _check(self, sim: BatchSim) -> None:
        p = sim.params
        n = p.n
        check_obs_dim(
            self.policy,
            obstacle_obs_dim(p),
            f"this scenario ({p.m} obstacles in {n}-D)",
            lambda d: obstacles_from_size(d, n, 3 * n + 4, n),  # obstacle_obs_dim: 4n + (m - 1) n + 4
            fix=f"use an adversary model trained on this scenario: {_ADV_FIX}",
        )

    def act(self, sim: BatchSim) -> FloatArray:
        p = sim.params
        obs = obstacle_observations(sim)
        B, m, d = obs.shape
        flat = obs.reshape(B * m, d)
        self._check(sim)
        if hasattr(self.policy, "predict"):
            act, _ = self.policy.predict(flat, deterministic=self.deterministic)
        else:
            act = self.policy(flat)
        act = np.asarray(act, dtype=np.float64).reshape(B, m, p.n)
        if not np.all(np.isfinite(act)):
            raise ValueError(f"adversary policy {self.name!r} returned NaN or inf actions")
        return np.clip(act, -1.0, 1.0) * sim.v_obstacle_max[:, None, None]


def load_ppo_adversary(path: str, deterministic: bool = True) -> PolicyAdversary:
    """An SB3 PPO model saved as ``.zip`` (``ppo:PATH``) wrapped as an adversary shared by all obstacles."""
    model = load_sb3_model(path, _ADV_FIX)
    return PolicyAdversary(model, deterministic=deterministic, name=f"ppo:{path}")


registry.register("adversary", "ppo", load_ppo_adversary, source="navgame")
