"""``navgame train-robot``: train the PPO robot baseline against swarming and blocking obstacles.

Read top to bottom: the hyperparameters (:class:`RobotTrainConfig`), the environment (navgame's
:class:`~navgame.envs.vec.RobotVecEnv` with a per-episode mix of adversaries and a progress-shaping wrapper), PPO,
checkpoints, and the evaluation that writes ``eval.csv``.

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
import csv
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navgame.cli import Command

os.environ.setdefault("OMP_NUM_THREADS", "1")  # small MLPs: one thread is fastest (and the machine is shared)

import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from navgame.policies import Adversary, make_adversary  # noqa: E402
from navgame.sim import CAPTURE, COLLISION, TIMEOUT, BatchSim  # noqa: E402
from training.config import ConfigError, ConfigIO, read_toml_table  # noqa: E402

__all__ = [
    "RobotTrainConfig",
    "MixedAdversary",
    "progress_shaping",
    "make_env",
    "train",
    "evaluate",
    "run_episodes",
    "add_arguments",
    "run",
]

EVAL_SEED_BASE = 7_000_000_000
"""Evaluation starts use seeds ``EVAL_SEED_BASE + i``: disjoint from training's ``seed * 2**32 + e``."""


# ------------------------------------------------------------------------------------ config


@dataclass
class RobotTrainConfig(ConfigIO):
    """Every setting of a robot training run (logged to ``config.json``). Timesteps are robot-steps (one
    world for one step). Loading (``from_dict``, ``from_toml`` with a ``[train_robot]`` table) is
    :class:`training.config.ConfigIO`'s."""

    TOML_TABLE = "train_robot"

    # --- the game
    scenario: str = "swarm4"
    adversary: str = "swarm,blocker"
    """Comma-separated adversary specs; each episode gets one, by its seed (bare names that are the
    scenario's own adversary get its options: see :func:`resolve_adversary`)."""
    speed_ratio: float = 3.0
    """The robot's speed cap is ``speed_ratio * v_obstacle_max`` of the scenario."""
    ratios: list[float] | None = field(default_factory=lambda: [2.0, 3.0])
    """Per-episode speed ratios (RobotVecEnv's curriculum); ``None``: all at ``speed_ratio``."""
    horizon: int | None = 600
    """Episode length in steps during training (``None``: the scenario's); evaluation uses the scenario's."""
    progress_shaping: float = 1.0
    """Weight of the potential-based progress term (:func:`progress_shaping`; 0: off)."""
    phi_shaping: float = 0.0
    """RobotVecEnv's ``reward_shaping`` (potential-based on phi; 0: off)."""
    # --- the run
    timesteps: int = 200_000
    seed: int = 0
    n_worlds: int = 32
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
    log_std_init: float = -0.5
    # --- bookkeeping
    checkpoint_every: int = 50_000
    eval_episodes: int = 100
    """Episodes per (controller, adversary, ratio) cell of the final evaluation (0: skip it)."""
    eval_ratios: list[float] = field(default_factory=lambda: [2.0, 3.0])
    eval_adversaries: list[str] = field(default_factory=lambda: ["swarm", "blocker"])

    def __post_init__(self) -> None:
        checks = {
            "timesteps": self.timesteps >= 1,
            "n_worlds": self.n_worlds >= 1,
            "n_steps": self.n_steps >= 2,
            "batch_size": self.batch_size >= 2,
            "n_epochs": self.n_epochs >= 1,
            "speed_ratio": self.speed_ratio > 0 and math.isfinite(self.speed_ratio),
            "horizon": self.horizon is None or self.horizon >= 1,
            "seed": self.seed >= 0,
            "checkpoint_every": self.checkpoint_every >= 1,
            "eval_episodes": self.eval_episodes >= 0,
            "adversary": bool(_split_specs(self.adversary)),
            "ratios": self.ratios is None or (len(self.ratios) >= 1 and all(r > 0 for r in self.ratios)),
            "eval_ratios": all(float(r) > 0 for r in self.eval_ratios),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ConfigError(
                "robot training setting(s) out of range: "
                + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad)
            )

    def adversary_list(self) -> list[str]:
        """The adversary specs of :attr:`adversary`."""
        return _split_specs(self.adversary)

    @classmethod
    def _validate(cls, kw: dict[str, Any], source: str) -> None:
        for key in ("eval_ratios", "eval_adversaries"):
            if key in kw and not isinstance(kw[key], list):
                raise ConfigError(f"{source}: {key} must be a list, got {kw[key]!r}")


def _split_specs(text: str) -> list[str]:
    """``"swarm:nu1=3,nu2=5,blocker"`` -> ``["swarm:nu1=3,nu2=5", "blocker"]`` (options contain ``=``)."""
    out: list[str] = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        if out and "=" in part and ":" not in part:
            out[-1] += "," + part
        else:
            out.append(part)
    return out


def resolve_adversary(spec: str, scenario: str) -> str:
    """A bare adversary name that is the scenario's own adversary gets the scenario's calibrated options.

    ``swarm4``'s swarm is ``swarm:nu1=3,nu2=5`` (the potential's minimum at 0.4 rho0); plain ``swarm`` there
    means that one, not the class defaults. Specs with options are used as given.
    """
    from navgame.game import scenarios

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

    def reset(self, sim: BatchSim) -> None:
        for a in self.adversaries:
            a.reset(sim)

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


def progress_shaping(venv: Any, n: int, weight: float = 1.0) -> Any:
    """Wrap ``venv`` so that ``weight * (d_{t-1} - d_t)`` is added to the reward, ``d`` the robot-target
    distance over rho0.

    ``d`` is read from the robot observation (slice ``n:2n`` is ``(x_T - x) / rho0``); at an episode's end
    ``d_t`` comes from ``terminal_observation``. The term telescopes to ``weight * (d_0 - d_T)`` per episode:
    potential-based shaping (Ng et al. 1999) that only densifies the sparse capture / collision signal.
    """
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ProgressShaping(
        VecEnvWrapper
    ):  # built here: importing SB3 is slow, `navgame --help` should not pay it
        def __init__(self) -> None:
            super().__init__(venv)
            self._d = np.zeros(self.num_envs)

        @staticmethod
        def _dist(obs: Any) -> NDArray[np.float64]:
            return np.linalg.norm(np.asarray(obs, np.float64)[..., n : 2 * n], axis=-1)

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
            rew = rew + (weight * (self._d - d_end)).astype(np.float32)
            self._d = d_new
            return obs, rew, dones, infos

    return ProgressShaping()


def make_env(cfg: RobotTrainConfig) -> Any:
    """The training VecEnv: :class:`navgame.envs.vec.RobotVecEnv` with the adversary mix, ``VecMonitor`` (episode
    statistics with ``is_capture`` / ``is_collision``) and the progress shaping."""
    from stable_baselines3.common.vec_env import VecMonitor

    from navgame.envs.vec import RobotVecEnv

    env = RobotVecEnv(
        cfg.scenario,
        n_worlds=cfg.n_worlds,
        adversary=MixedAdversary([resolve_adversary(a, cfg.scenario) for a in cfg.adversary_list()]),
        speed_ratio=cfg.speed_ratio,
        ratios=cfg.ratios,
        reward_shaping=cfg.phi_shaping,
        seed=cfg.seed,
        overrides={"horizon": cfg.horizon} if cfg.horizon is not None else None,
    )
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

    Checkpoints, resume and the run's ``config.json`` follow ``navgame train-adversary`` (the helpers are
    :mod:`training.adversary`'s): checkpoints at rollout boundaries every ``checkpoint_every`` timesteps,
    ``--resume`` continues from the latest one up to the same total.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    from training.adversary import (
        CHECKPOINT_PREFIX,
        _callbacks,
        _versions,
        latest_checkpoint,
        start_or_resume,
    )

    torch.set_num_threads(1)
    out = Path(out)
    ckpt_dir = out / "checkpoints"

    # 1. a fresh run or the latest checkpoint
    ckpt = start_or_resume(out, resume)

    # 2. environment and model
    env = make_env(cfg)
    rollout = cfg.n_steps * env.num_envs
    if ckpt is None:
        set_random_seed(cfg.seed)
        env.seed(cfg.seed)
        model = PPO(
            "MlpPolicy",
            env,
            n_steps=cfg.n_steps,
            batch_size=min(cfg.batch_size, rollout),
            n_epochs=cfg.n_epochs,
            learning_rate=cfg.learning_rate,
            gamma=cfg.gamma,
            gae_lambda=cfg.gae_lambda,
            clip_range=cfg.clip_range,
            ent_coef=cfg.ent_coef,
            vf_coef=cfg.vf_coef,
            max_grad_norm=cfg.max_grad_norm,
            policy_kwargs={"net_arch": list(cfg.net_arch), "log_std_init": cfg.log_std_init},
            tensorboard_log=str(out / "tb"),
            device="cpu",
            verbose=verbose,
        )
        history: list[dict[str, Any]] = []
    else:
        model = PPO.load(str(ckpt), env=env, device="cpu", tensorboard_log=str(out / "tb"))
        if model.n_steps != cfg.n_steps or model.n_envs != env.num_envs:
            raise ValueError(
                f"checkpoint {ckpt.name} was trained with n_steps={model.n_steps}, {model.n_envs} worlds; the "
                f"config asks for n_steps={cfg.n_steps}, {env.num_envs}: resume with the run's own config"
            )
        set_random_seed(cfg.seed + model.num_timesteps)  # fresh randomness after the resume point
        env.seed(cfg.seed)
        env.unwrapped.skip_episodes(model.num_timesteps + cfg.n_worlds)  # episode seeds not yet used
        try:
            history = list(json.loads((out / "config.json").read_text()).get("history", []))
        except (OSError, json.JSONDecodeError):
            history = []
    start = int(model.num_timesteps)
    history.append({"command": command or "train()", "start_timesteps": start, "time": time.ctime()})
    _write_run_json(out, cfg, {"command": history[0]["command"], "history": history, "versions": _versions(),
                               "rollout_timesteps": rollout})  # fmt: skip

    # 3. learn: checkpoints at rollout boundaries, outcome rates in tb, optional progress bar
    RolloutCheckpoint, _eval, OutcomeLogger, TqdmProgress = _callbacks()
    ckpt_cb = RolloutCheckpoint(cfg.checkpoint_every, str(ckpt_dir), save_vecnormalize=False)
    callbacks: list[Any] = [ckpt_cb, OutcomeLogger()]
    if progress:
        callbacks.append(TqdmProgress(cfg.timesteps))
    t0 = time.perf_counter()
    if cfg.timesteps > start:
        model.learn(
            total_timesteps=cfg.timesteps - start,
            callback=callbacks,
            reset_num_timesteps=ckpt is None,
            tb_log_name="ppo_robot",
        )
    wall = time.perf_counter() - t0

    # 4. final checkpoint and model
    ckpt_cb.model = model
    if latest_checkpoint(out) != ckpt_dir / f"{CHECKPOINT_PREFIX}_{model.num_timesteps}_steps.zip":
        ckpt_cb.save_now()
    model.save(str(out / "model.zip"))
    history[-1]["train_wall_s"] = round(wall, 1)
    _write_run_json(out, cfg, {"final_timesteps": int(model.num_timesteps), "history": history,
                               "train_wall_s": round(sum(h.get("train_wall_s", 0.0) for h in history), 1)})  # fmt: skip
    env.close()
    return out / "model.zip"


def _write_run_json(out: Path, cfg: RobotTrainConfig, extra: dict[str, Any]) -> None:
    """Merge ``extra`` and the config into ``out/config.json`` (atomically)."""
    path = out / "config.json"
    data: dict[str, Any] = {}
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError:
            data = {}
    data.update({"config": cfg.to_dict(), **extra})
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    tmp.replace(path)


# ---------------------------------------------------------------------------------- evaluation


def run_episodes(
    scenario: str,
    controller: Any,
    adversary: str,
    speed_ratio: float,
    episodes: int,
    seed0: int = EVAL_SEED_BASE,
) -> dict[str, Any]:
    """``episodes`` games in one batch (seeds ``seed0, seed0 + 1, ...``); counts, rates, Wilson 95 %."""
    from navgame.bench.stats import wilson_interval
    from navgame.game import scenarios
    from navgame.policies import make_controller

    sc = scenarios.make(scenario, speed_ratio=speed_ratio)
    sim = BatchSim(sc.params, make_controller(controller))
    seeds = seed0 + np.arange(episodes, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv = make_adversary(resolve_adversary(adversary, scenario))
    adv.reset(sim)
    while not sim.done.all():
        sim.step(adv.act(sim))
    s = sim.state
    assert s is not None
    row: dict[str, Any] = {"episodes": episodes}
    for name, code in (("capture", CAPTURE), ("collision", COLLISION), ("timeout", TIMEOUT)):
        k = int((s.outcome == code).sum())
        lo, hi = wilson_interval(k, episodes)
        row[name] = k
        row[f"{name}_rate"] = round(k / episodes, 4)
        row[f"{name}_lo"] = round(float(lo), 4)
        row[f"{name}_hi"] = round(float(hi), 4)
    row["mean_steps"] = round(float(s.steps.mean()), 1)
    return row


def evaluate(
    model_path: str | Path,
    scenario: str,
    adversaries: Sequence[str],
    ratios: Sequence[float],
    episodes: int,
    csv_path: str | Path | None = None,
    baselines: Sequence[str] = ("navfn",),
) -> list[dict[str, Any]]:
    """The trained robot and ``baselines`` (``"navfn"``: the scenario's own controller) against each adversary
    at each ratio, on the same starts; rows written to ``csv_path`` if given."""
    from baselines.ppo_robot import PPORobotController
    from navgame.game import scenarios

    robot = PPORobotController(model_path)
    own = scenarios.make(scenario).controller
    ctrls: list[tuple[str, Any]] = [("ppo", robot)] + [(b, own if b == "navfn" else b) for b in baselines]
    rows = []
    for adv in adversaries:
        for r in ratios:
            for label, ctrl in ctrls:
                res = run_episodes(scenario, ctrl, adv, float(r), episodes)
                spec = ctrl.spec() if hasattr(ctrl, "spec") else str(ctrl)
                rows.append({"controller": label, "spec": spec, "adversary": resolve_adversary(adv, scenario),
                             "speed_ratio": float(r), **res})  # fmt: skip
    if csv_path is not None and rows:
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return rows


# ------------------------------------------------------------------------------------------ CLI


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``navgame train-robot`` (flags override ``--config``, which overrides the defaults)."""
    p.add_argument("--scenario", default=None, help="scenario name (default swarm4)")
    p.add_argument(
        "--adversary",
        default=None,
        help="adversary spec(s), comma-separated; each episode gets one (default swarm,blocker)",
    )
    p.add_argument("--speed-ratio", type=float, default=None, help="robot cap / obstacle cap (default 3)")
    p.add_argument(
        "--ratios", default=None, help="per-episode speed ratios, comma-separated (default 2,3); 'none': off"
    )
    p.add_argument("--timesteps", type=int, default=None, help="robot-steps in total (default 200000)")
    p.add_argument("--n-worlds", type=int, default=None, help="worlds simulated at once (default 32)")
    p.add_argument("--seed", type=int, default=None, help="seed of PPO and of the episode starts (default 0)")
    p.add_argument("--config", default=None, help="TOML file with RobotTrainConfig keys")
    p.add_argument(
        "--out", required=True, help="run directory (model.zip, config.json, checkpoints, tb, eval.csv)"
    )
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--eval-episodes", type=int, default=None, help="episodes per evaluation cell (0: none)")
    p.add_argument(
        "--eval-adversaries",
        default=None,
        help="adversaries of the final evaluation, comma-separated (default swarm,blocker)",
    )
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (1 prints the training tables)")


def config_from_args(args: argparse.Namespace) -> RobotTrainConfig:
    """defaults < the run's saved config (with ``--resume``) < ``--config FILE`` < explicit flags."""
    d: dict[str, Any] = {}
    saved = Path(args.out) / "config.json"
    if args.resume and saved.is_file():
        try:
            d.update(json.loads(saved.read_text())["config"])
        except (json.JSONDecodeError, KeyError) as exc:
            raise ConfigError(f"run config {str(saved)!r} is unreadable ({exc}); start a new --out") from exc
    if args.config:
        d.update(read_toml_table(args.config, RobotTrainConfig.TOML_TABLE))
    flags = {
        "scenario": args.scenario,
        "adversary": args.adversary,
        "speed_ratio": args.speed_ratio,
        "timesteps": args.timesteps,
        "n_worlds": args.n_worlds,
        "seed": args.seed,
        "eval_episodes": args.eval_episodes,
    }
    d.update({k: v for k, v in flags.items() if v is not None})
    if getattr(args, "eval_adversaries", None):
        d["eval_adversaries"] = _split_specs(args.eval_adversaries)
    if args.ratios is not None:
        d["ratios"] = None if args.ratios.strip().lower() == "none" else args.ratios
    return RobotTrainConfig.from_dict(d, source=args.config or "command line")


def run(args: argparse.Namespace) -> int:
    """``navgame train-robot``."""
    try:
        cfg = config_from_args(args)
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    out = Path(args.out)
    if sys.argv[1:2] == ["train-robot"]:
        command = "navgame train-robot " + " ".join(sys.argv[2:])
    else:
        command = f"navgame train-robot --out {args.out}"
    model = train(cfg, out, resume=args.resume, progress=args.progress, command=command, verbose=args.verbose)
    meta = json.loads((out / "config.json").read_text())
    print(f"{meta['final_timesteps']} timesteps in {meta['train_wall_s']} s of training -> {model}")
    if cfg.eval_episodes > 0:
        t0 = time.perf_counter()
        rows = evaluate(
            model, cfg.scenario, cfg.eval_adversaries, cfg.eval_ratios, cfg.eval_episodes, out / "eval.csv"
        )
        _write_run_json(out, cfg, {"eval": rows, "eval_wall_s": round(time.perf_counter() - t0, 1)})
        for r in rows:
            print(
                f"{r['controller']:6s} vs {r['adversary']:18s} ratio {r['speed_ratio']:g}: capture "
                f"{r['capture_rate']:.2f} [{r['capture_lo']:.2f}, {r['capture_hi']:.2f}], collision "
                f"{r['collision_rate']:.2f} [{r['collision_lo']:.2f}, {r['collision_hi']:.2f}]"
            )
    return 0


COMMAND = Command(
    help="train the PPO robot baseline against scripted or learned obstacles",
    add_arguments=add_arguments,
    run=run,
)
