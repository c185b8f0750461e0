"""Learned policies: SB3 models saved as ``.zip``, found from any working directory, loaded with errors
that say what is wrong, and run as obstacle policies (``ppo:PATH``).

A model ``DIR/model.zip`` may have a provenance file beside it (``DIR/model.json`` or the training run's
``config.json``): when the model's observation shape does not fit the scenario, the error names what the
model was trained for.

Residual adversaries
--------------------

A *residual* model (residual policy learning: Silver et al. 2018, Johannink et al. 2019; ``navgame
train-adversary --base SPEC``) learns a correction to a scripted adversary, its *base*. Obstacle ``i`` of a
world whose speed cap is ``v`` moves at

    ``velocity_i = clip_norm(clip_norm(base.act(sim)[:, i], v) + residual_scale * a_i * v, v)``

(:func:`compose_residual`; the inner ``clip_norm`` is the base's effective velocity, the simulator caps every
command at ``v``, so a base that asks for more, such as a one-step tracking velocity, does not drown the
residual), ``a_i`` in ``[-1, 1]^n`` the shared policy's action; a row whose residual is exactly zero passes
the base's own command to the simulator, so a zero residual plays the base bit for bit. The policy observes
the usual obstacle observation with the base's velocity over the cap appended (:func:`residual_features`,
``n`` numbers in ``[-1, 1]``). The model is self-describing: its zip stores ``{"base": SPEC, "scale": s}`` as
the model attribute ``navgame_residual`` (:data:`RESIDUAL_ATTR`; SB3 saves the attributes of a model and
restores them on load), and ``ppo:PATH`` runs base plus residual from that alone (``ppo:PATH,base=SPEC`` plays
the same correction on another base, e.g. a residual trained on ``portfolio`` on ``portfolio_snare``).

A *gated* residual (``"gate": true`` in the attribute; ``navgame train-adversary --residual-gate``) corrects its
base only in the worlds where the base does not forecast a block: its base must forecast (a portfolio, whose
:attr:`~navgame.policies.portfolio.Portfolio.blocked` says where its last plan found a member that blocks the
robot). Where the portfolio has found a block the portfolio plays alone, exactly as forecast (its forecasts
play the members alone, which is then what is played); where every member fails, the learned correction acts
on the member that delays capture most, and the world is re-planned from wherever the correction has taken it.
"""

from __future__ import annotations

import json
import math
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from navgame import registry
from navgame.compat import moved
from navgame.policies.adversaries import Adversary
from navgame.policies.inference import mean_actions
from navgame.policies.joint import JointAdversary, joint_of
from navgame.policies.portfolio import Portfolio
from navgame.sim import BatchSim, reset_hook
from navgame.sim.observations import obstacle_obs_dim, obstacle_observations

__all__ = [
    "PolicyAdversary",
    "RESIDUAL_ATTR",
    "residual_of",
    "residual_gated",
    "residual_gate",
    "check_gate_base",
    "residual_features",
    "compose_residual",
    "build_base",
    "base_velocity",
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


RESIDUAL_ATTR = "navgame_residual"
"""The model attribute ``{"base": SPEC, "scale": s}`` of a residual adversary (saved in its zip by SB3)."""


def residual_of(model: Any) -> tuple[str, float] | None:
    """``(base spec, residual scale)`` of a residual model (its :data:`RESIDUAL_ATTR`), ``None`` for a plain one;
    a malformed attribute is a ``ValueError``."""
    info = getattr(model, RESIDUAL_ATTR, None)
    if info is None:
        return None
    f = getattr(model, "navgame_file", None)
    if (
        not isinstance(info, dict)
        or not isinstance(info.get("base"), str)
        or not isinstance(info.get("scale"), int | float)
        or not float(info["scale"]) > 0
    ):
        raise ValueError(
            f"model {str(f) if f else ''!r} has a malformed {RESIDUAL_ATTR} {info!r}: expected "
            "{'base': 'SPEC', 'scale': s > 0}; retrain it with `navgame train-adversary --base SPEC`"
        )
    return info["base"], float(info["scale"])


def residual_gated(model: Any) -> bool:
    """Whether a residual model is gated (its :data:`RESIDUAL_ATTR` has ``"gate": true``; see the module
    docstring); ``False`` for a plain model or an ungated residual."""
    info = getattr(model, RESIDUAL_ATTR, None)
    return isinstance(info, dict) and info.get("gate") is True


def residual_gate(base: Adversary, sim: BatchSim) -> NDArray[np.bool_]:
    """Per world (B,), where a gated residual may correct ``base``: where the base's last plan forecast no
    block (``~base.blocked``; read after ``base.act(sim)``, which plans)."""
    blocked: NDArray[np.bool_] = np.asarray(getattr(base, "blocked"), np.bool_)  # noqa: B009 (not on Adversary)
    if blocked.shape != (sim.batch_size,):
        raise ValueError(
            f"gated residual: the base {base.spec()!r} forecast {blocked.shape} worlds, the simulator has "
            f"{sim.batch_size}: call reset(sim) first"
        )
    return ~blocked


def check_gate_base(base: Adversary) -> None:
    """A gated residual's base must forecast (have a per-world ``blocked``): a one-line ValueError otherwise."""
    if not hasattr(base, "blocked"):
        raise ValueError(
            f"a gated residual needs a base that forecasts blocks (portfolio, portfolio_snare), not "
            f"{base.spec()!r}: drop the gate or use a portfolio base"
        )


def _caps(sim: BatchSim) -> FloatArray:
    return sim.v_obstacle_max[:, None, None]


def base_velocity(base: Adversary, sim: BatchSim) -> FloatArray:
    """``base.act(sim)`` as float64, checked to be (B, m, n)."""
    v = np.asarray(base.act(sim), dtype=np.float64)
    shape = sim.state.obstacles.shape
    if v.shape != shape:
        raise ValueError(f"residual base {base.spec()!r} returned velocities of shape {v.shape}, not {shape}")
    return v


def residual_features(base_velocity: FloatArray, sim: BatchSim) -> NDArray[np.float32]:
    """What a residual policy observes of its base: the base's velocity capped at and divided by each world's
    obstacle speed cap, (B, m, n) float32 in ``[-1, 1]``."""
    base = np.ascontiguousarray(base_velocity, dtype=np.float64)
    out = np.empty(base.shape, np.float32)
    _features_into(base, np.ascontiguousarray(sim.v_obstacle_max, dtype=np.float64), out)
    return out


def compose_residual(
    base_velocity: FloatArray,
    action: FloatArray,
    scale: float,
    sim: BatchSim,
    gate: NDArray[np.bool_] | None = None,
) -> FloatArray:
    """The obstacles' velocities (B, m, n) of a residual adversary: ``clip_norm(clip_norm(base) + scale *
    clip(a, -1, 1) * v, v)`` with ``v`` each world's obstacle speed cap; rows whose residual is exactly zero
    get the base's own velocity (capped by the simulator exactly as for the base alone), and so do the worlds
    where ``gate`` ((B,) bool, a gated residual's :func:`residual_gate`) is False."""
    base = np.ascontiguousarray(base_velocity, dtype=np.float64)
    act = np.ascontiguousarray(np.broadcast_to(np.asarray(action, dtype=np.float64), base.shape))
    B = base.shape[0]
    on = np.ones(B, np.bool_) if gate is None else np.ascontiguousarray(np.broadcast_to(gate, (B,)), np.bool_)
    out = np.empty_like(base)
    _compose_into(base, act, float(scale), np.ascontiguousarray(sim.v_obstacle_max, np.float64), on, out)
    return out


# The two kernels do numpy's arithmetic of clip_norm, np.clip and np.where element by element, in the same
# order (a row's squared norm summed left to right, as numpy sums fewer than 8 numbers), so they give the bits
# the array expressions in their docstrings give (tests/test_inference.py compares them).


@numba.njit(cache=True)
def _norm_factor(v: FloatArray, cap: float) -> float:
    """The factor clip_norm scales the row ``v`` by: ``cap / |v|`` above the cap, else 1."""
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    sp = math.sqrt(s)
    return cap / sp if sp > cap else 1.0


@numba.njit(cache=True)
def _features_into(base: FloatArray, cap: FloatArray, out: NDArray[np.float32]) -> None:
    B, m, n = base.shape
    for b in range(B):
        den = max(cap[b], 1e-300)
        for i in range(m):
            f = _norm_factor(base[b, i], cap[b])
            for a in range(n):
                u = (base[b, i, a] * f) / den
                out[b, i, a] = -1.0 if u < -1.0 else (1.0 if u > 1.0 else u)


@numba.njit(cache=True)
def _compose_into(
    base: FloatArray, act: FloatArray, scale: float, cap: FloatArray, gate: NDArray[np.bool_], out: FloatArray
) -> None:
    B, m, n = base.shape
    tmp = np.empty(n)
    for b in range(B):
        c = cap[b]
        for i in range(m):
            moved = False
            for a in range(n):
                x = act[b, i, a]
                x = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
                d = (scale * x) * c if gate[b] else 0.0
                tmp[a] = d
                moved = moved or d != 0.0
            if not moved:
                for a in range(n):
                    out[b, i, a] = base[b, i, a]
                continue
            f = _norm_factor(base[b, i], c)
            for a in range(n):
                tmp[a] = base[b, i, a] * f + tmp[a]
            f = _norm_factor(tmp, c)
            for a in range(n):
                out[b, i, a] = tmp[a] * f


def build_base(spec: str | Adversary) -> Adversary:
    """The base adversary of a residual (a spec or an :class:`Adversary`); a bad spec is a ``RegistryError``."""
    if isinstance(spec, Adversary):
        return spec
    adv = registry.build("adversary", spec)
    if not callable(getattr(adv, "act", None)):
        raise registry.RegistryError(f"residual base {spec!r} built a {type(adv).__name__} without act(sim)")
    return adv


_ADV_FIX = (
    "train one with `navgame train-adversary --out DIR` and pass 'ppo:DIR/model.zip', or use the shipped "
    "'ppo:training/models/ppo_swarm4_r3.zip'"
)


class PolicyAdversary(Adversary):
    """Runs a policy shared by all obstacles on :func:`navgame.sim.observations.obstacle_observations`.

    ``policy`` is an SB3 model (anything with ``predict(obs, deterministic=True)``) or a callable mapping
    observations (N, obs_dim) to actions (N, n) in [-1, 1]; actions are scaled by ``v_obstacle_max``.

    ``base`` (a spec or an :class:`Adversary`) makes it a residual adversary (see the module docstring): the
    policy observes the base's velocity as well and its action is a correction of ``residual_scale`` times
    the cap to it. Default: what the model says (:func:`residual_of`), else a plain policy; a ``base`` given
    with a residual model replaces its stored base (the stored scale stays). ``gate``: a gated residual
    (default: what the model says, :func:`residual_gated`).
    """

    name = "policy"

    def __init__(
        self,
        policy: Any,
        deterministic: bool = True,
        name: str = "policy",
        base: str | Adversary | None = None,
        residual_scale: float | None = None,
        gate: bool | None = None,
    ) -> None:
        self.policy = policy
        self.deterministic = deterministic
        # an SB3 model runs straight through its network (bit for bit its predict), a callable as it is
        self._actions = mean_actions(policy, deterministic) if hasattr(policy, "predict") else None
        self.name = name
        stored = residual_of(policy)
        if stored is not None:
            base = stored[0] if base is None else base
            residual_scale = stored[1] if residual_scale is None else residual_scale
        self.gate = residual_gated(policy) if gate is None else bool(gate)
        if self.gate and base is None:
            raise ValueError(f"adversary {name!r}: a gated residual needs a base (a portfolio)")
        self.residual_scale = 0.5 if residual_scale is None else float(residual_scale)
        if base is not None and not (self.residual_scale > 0 and np.isfinite(self.residual_scale)):
            raise ValueError(f"residual_scale must be a finite number > 0, got {residual_scale!r}")
        self.base_spec = base if isinstance(base, str) or base is None else base.spec()
        if base is None:
            self.base: Adversary | None = None
        else:
            try:
                self.base = build_base(base)
            except ValueError as exc:
                raise ValueError(
                    f"adversary {name!r} is a residual on base {self.base_spec!r}: {exc}"
                ) from None
            if self.gate:
                check_gate_base(self.base)  # its forecasts play the members alone: what blocked worlds play
            elif isinstance(self.base, Portfolio):
                # the portfolio's forecasts play each member with this residual on top: what is then played
                self.base.play_as = self.on_base

    def on_base(self, base: Adversary) -> PolicyAdversary:
        """The same policy as an (ungated) residual on another base (a portfolio's member, for its forecasts)."""
        return PolicyAdversary(
            self.policy, self.deterministic, f"{self.name} on {base.spec()}", base, self.residual_scale, False
        )

    def reset(self, sim: BatchSim, mask: NDArray[np.bool_] | None = None) -> None:
        """Check at the episode's start that the model observes what this scenario gives; reset the base with
        the worlds ``mask``."""
        self._check(sim)
        if self.base is not None:
            reset_hook(self.base, sim, mask)

    def _check(self, sim: BatchSim) -> None:
        p = sim.params
        n = p.n
        extra = n if self.base is not None else 0
        what = f"this scenario ({p.m} obstacles in {n}-D)"
        if self.base is not None:
            what += f" with the {n} base-velocity numbers of its residual on {self.base_spec!r}"
        check_obs_dim(
            self.policy,
            obstacle_obs_dim(p) + extra,
            what,
            # obstacle_obs_dim: 4n + (m - 1) n + 4, plus n for a residual's base velocity
            lambda d: obstacles_from_size(d, n, 3 * n + 4 + extra, n),
            fix=f"use an adversary model trained on this scenario: {_ADV_FIX}",
        )

    def act(self, sim: BatchSim) -> FloatArray:
        p = sim.params
        obs = obstacle_observations(sim)
        base_v = None
        if self.base is not None:
            base_v = base_velocity(self.base, sim)
            obs = np.concatenate([obs, residual_features(base_v, sim)], axis=-1)
        B, m, d = obs.shape
        flat = obs.reshape(B * m, d)
        self._check(sim)
        if self._actions is not None:  # finished worlds' rows are skipped (their commands are discarded)
            act = self._actions(flat, np.repeat(~sim.done, m))
        else:
            act = self.policy(flat)
        act = np.asarray(act, dtype=np.float64).reshape(B, m, p.n)
        if not np.all(np.isfinite(act)):
            raise ValueError(f"adversary policy {self.name!r} returned NaN or inf actions")
        if base_v is not None:
            assert self.base is not None
            gate = residual_gate(self.base, sim) if self.gate else None
            return compose_residual(base_v, act, self.residual_scale, sim, gate)
        return np.clip(act, -1.0, 1.0) * sim.v_obstacle_max[:, None, None]


def load_ppo_adversary(
    path: str, deterministic: bool = True, base: str | None = None
) -> PolicyAdversary | JointAdversary:
    """An SB3 PPO model saved as ``.zip`` (``ppo:PATH``) wrapped as an adversary shared by all obstacles; a
    residual model (:data:`RESIDUAL_ATTR`) runs with its base, or with ``base`` (``ppo:PATH,base=SPEC``)."""
    model = load_sb3_model(path, _ADV_FIX)
    if joint_of(model) is not None:  # one policy for the whole team (navgame.policies.joint)
        if base is not None:
            raise ValueError(
                f"ppo:{path}: base={base!r} needs a residual model; this one is a joint adversary"
            )
        # local: the joint network's module imports torch, loaded here only with a learned policy
        from navgame.policies.joint_net import fast_actions

        return JointAdversary(
            model, name=f"ppo:{path}", deterministic=deterministic, actions=fast_actions(model, deterministic)
        )
    if base is not None and residual_of(model) is None:
        raise ValueError(
            f"ppo:{path}: base={base!r} needs a residual model; this one plays velocities itself"
        )
    name = f"ppo:{path}" if base is None else f"ppo:{path},base={base}"
    return PolicyAdversary(model, deterministic=deterministic, name=name, base=base)


registry.register("adversary", "ppo", load_ppo_adversary, source="navgame")


__getattr__ = moved(
    __name__,
    {
        "clip_norm": "navgame.policies.adversaries",
        "command_over_cap": "navgame.policies.adversaries",
    },
)
"""Names that moved out of this module in 0.3 still import from here, with a DeprecationWarning."""
