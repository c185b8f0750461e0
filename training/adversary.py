"""Train PPO obstacles against the navigation-function robot: ``navgame train-adversary``.

A CleanRL-style script: read :func:`train` top to bottom. Hyperparameters live in one dataclass
(:class:`training.config.TrainConfig`, loadable from TOML with ``--config``), saved with the run.

The game (see :mod:`navgame.envs.vec` for the tables)
------------------------------------------------

* **Agents**: every obstacle of every world, one shared policy (parameter sharing). The robot runs the
  scenario's controller (the navigation function), which is what we red-team.
* **Observation** of obstacle ``i`` (:mod:`navgame.sim.observations`): ego-centric and scale-free: own position, robot and
  target relative to it, the other obstacles relative to it (cyclic order), the robot's velocity over its cap,
  radii over ``rho0``, ``1 / speed_ratio``, the time fraction.
* **Action**: a velocity in ``[-1, 1]^n`` times the obstacle speed cap (norm capped); the simulator keeps the
  obstacles valid (they slide rather than touch) whatever they ask for.
* **Reward** (zero-sum around capture): ``-1`` when the robot captures the target, ``+collision_reward`` when
  it collides (default 1, the negative of the robot's -1), ``0`` on timeout; plus the switchable
  potential-based shaping ``reward_shaping * (phi_t - phi_{t-1})`` (``reward_shaping = 0`` turns it off). The
  shaping telescopes over an episode, so it only densifies the signal: obstacles are paid for keeping the robot
  where the navigation function is high (far from the target, close to obstacles).

Outputs in ``--out DIR``
------------------------

==========================  ==================================================================================
``model.zip``               the final policy; use it as ``adversary="ppo:DIR/model.zip"``
``config.json``             the config, the command, package versions, rollout size, final timestep count
``checkpoints/``            ``rl_model_<T>_steps.zip`` (+ ``rl_model_vecnormalize_<T>_steps.pkl`` with
                            ``normalize``), saved at rollout boundaries every ``checkpoint_every`` timesteps
``tb/``                     TensorBoard logs (``tensorboard --logdir DIR/tb``)
``eval.csv``                capture / collision / timeout rates of the deterministic policy, with 95 % Wilson
                            intervals, every ``eval_every`` timesteps and at the end
``best_model.zip``          the evaluated policy with the lowest capture rate (the deterministic policy's
                            strength is not monotone in training time)
==========================  ==================================================================================

Budgets: PPO's ``learn(N)`` collects whole rollouts of ``n_steps * num_envs`` timesteps (``num_envs =
n_worlds * m`` agent slots) and stops at the first rollout boundary at or past ``N``, so a run does
``ceil(N / rollout) * rollout`` timesteps (it overshoots ``N`` by less than one rollout). ``--resume`` reruns
with the same ``--out`` and continues from the latest checkpoint (model, optimizer state, VecNormalize
statistics, timestep count) up to the same total; the environments start fresh episodes.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import math
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navgame.cli import Command

os.environ.setdefault("OMP_NUM_THREADS", "1")  # small MLPs: one thread is fastest (and the machine is shared)

import numpy as np  # noqa: E402

from training.config import ConfigError, TrainConfig  # noqa: E402

__all__ = [
    "add_arguments",
    "run",
    "train",
    "make_env",
    "evaluate_adversary",
    "wilson_interval",
    "latest_checkpoint",
    "ship_model",
    "EvalResult",
]

CHECKPOINT_PREFIX = "rl_model"
_CKPT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


# ------------------------------------------------------------------------------------ statistics


def wilson_interval(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval for ``k`` successes in ``n`` trials, as floats (:mod:`navgame.bench.stats`);
    ``(0, 1)`` when ``n == 0``."""
    from navgame.bench.stats import wilson_interval as _wilson

    if n <= 0:
        return (0.0, 1.0)
    lo, hi = _wilson(k, n)
    return (float(lo), float(hi))


@dataclass
class EvalResult:
    """Outcome counts of evaluation episodes, with rates and 95 % Wilson intervals."""

    episodes: int
    captures: int
    collisions: int
    timeouts: int
    mean_steps: float

    @property
    def capture_rate(self) -> float:
        return self.captures / self.episodes

    @property
    def collision_rate(self) -> float:
        return self.collisions / self.episodes

    @property
    def timeout_rate(self) -> float:
        return self.timeouts / self.episodes

    @property
    def capture_ci(self) -> tuple[float, float]:
        return wilson_interval(self.captures, self.episodes)

    @property
    def collision_ci(self) -> tuple[float, float]:
        return wilson_interval(self.collisions, self.episodes)

    def to_dict(self) -> dict[str, Any]:
        """Counts, rates and intervals as a JSON-ready dict."""
        return {
            "episodes": self.episodes,
            "captures": self.captures,
            "collisions": self.collisions,
            "timeouts": self.timeouts,
            "capture_rate": self.capture_rate,
            "capture_ci95": list(self.capture_ci),
            "collision_rate": self.collision_rate,
            "collision_ci95": list(self.collision_ci),
            "timeout_rate": self.timeout_rate,
            "mean_steps": self.mean_steps,
        }

    def summary(self) -> str:
        lo, hi = self.capture_ci
        clo, chi = self.collision_ci
        return (
            f"capture {self.capture_rate:.3f} [{lo:.3f}, {hi:.3f}], collision {self.collision_rate:.3f} "
            f"[{clo:.3f}, {chi:.3f}], timeout {self.timeout_rate:.3f} over {self.episodes} episodes "
            f"(mean length {self.mean_steps:.0f} steps)"
        )


def evaluate_adversary(
    adversary: Any,
    scenario: str = "swarm4",
    speed_ratio: float = 3.0,
    episodes: int = 100,
    seed: int = 1_000_000,
    horizon: int | None = None,
) -> EvalResult:
    """Run ``episodes`` games (seeds ``seed, seed + 1, ...``) of ``scenario`` at ``speed_ratio`` in one batch.

    ``adversary``: a spec (``"swarm:nu1=3,nu2=5"``, ``"ppo:PATH"``), an :class:`~navgame.policies.adversaries.Adversary`,
    or an SB3 model (wrapped as a deterministic :class:`~navgame.policies.adversaries.PolicyAdversary`). The robot is the
    scenario's controller. Episodes depend only on their seed, not on the batch.
    """
    from navgame.game import scenarios
    from navgame.policies import Adversary, make_adversary
    from navgame.policies.learned import PolicyAdversary

    ov: dict[str, Any] = {"speed_ratio": float(speed_ratio)}
    if horizon is not None:
        ov["horizon"] = int(horizon)
    sc = scenarios.make(scenario, **ov)
    if isinstance(adversary, str | Adversary):
        adv = make_adversary(adversary)
    else:
        adv = PolicyAdversary(adversary, deterministic=True)
    sim = sc.make_sim()
    seeds = np.arange(seed, seed + episodes, dtype=np.int64)
    sim.reset(seeds, *sc.sample_start(seeds))
    adv.reset(sim)
    while not sim.done.all():
        sim.step(adv.act(sim))
    s = sim.state
    assert s is not None
    from navgame.sim import CAPTURE, COLLISION, TIMEOUT

    return EvalResult(
        episodes=int(episodes),
        captures=int((s.outcome == CAPTURE).sum()),
        collisions=int((s.outcome == COLLISION).sum()),
        timeouts=int((s.outcome == TIMEOUT).sum()),
        mean_steps=float(s.steps.mean()),
    )


# -------------------------------------------------------------------------------- environments


def _scenario_overrides(cfg: TrainConfig) -> dict[str, Any]:
    return {"horizon": cfg.horizon} if cfg.horizon is not None else {}


def make_env(cfg: TrainConfig) -> Any:
    """The training VecEnv (wrapped in ``VecMonitor``) for ``cfg.path``.

    ``native``: :class:`navgame.envs.vec.ObstacleVecEnv` over one BatchSim of ``n_worlds`` worlds.
    ``supersuit``: ``navgame.envs.pettingzoo.parallel_env`` (obstacles as agents) through
    ``ss.pettingzoo_env_to_vec_env_v1`` and ``ss.concat_vec_envs_v1(..., base_class="stable_baselines3")``,
    ``n_worlds`` copies, seeded through the env's ``reset(seed=...)`` (SuperSuit's ConcatVecEnv has no
    ``seed()``, so ``PPO(seed=...)`` would raise AttributeError there).
    """
    from stable_baselines3.common.vec_env import VecMonitor

    if cfg.path == "native":
        from navgame.envs.vec import ObstacleVecEnv

        venv: Any = ObstacleVecEnv(
            cfg.scenario,
            n_worlds=cfg.n_worlds,
            speed_ratio=cfg.speed_ratio,
            ratios=cfg.ratios,
            reward_shaping=cfg.reward_shaping,
            collision_reward=cfg.collision_reward,
            seed=cfg.seed,
            overrides=_scenario_overrides(cfg),
        )
    else:
        from navgame.envs.vec import supersuit_vec_env

        venv = supersuit_vec_env(_navgame_parallel_env(cfg), n_copies=cfg.n_worlds, seed=cfg.seed)
    return VecMonitor(venv, info_keywords=("is_capture", "is_collision") if cfg.path == "native" else ())


def _navgame_parallel_env(cfg: TrainConfig) -> Any:
    """``navgame.envs.pettingzoo.parallel_env`` with the obstacles as agents and the config's game settings."""
    try:
        from navgame.envs import pettingzoo as pz
    except ImportError as exc:
        raise ValueError(
            f"--path supersuit needs navgame.envs.pettingzoo (the PettingZoo env), which failed to import: {exc}"
        ) from exc
    if cfg.ratios is not None:
        raise ValueError("the speed-ratio curriculum (--ratios) needs --path native")
    return pz.parallel_env(
        scenario=cfg.scenario,
        speed_ratio=cfg.speed_ratio,
        robot_agent=False,
        reward_shaping=cfg.reward_shaping,
        collision_reward=cfg.collision_reward,
        **_scenario_overrides(cfg),
    )


# ---------------------------------------------------------------------------------- callbacks


def _callbacks() -> Any:
    """The callback classes (built lazily: importing SB3 is slow, ``navgame --help`` should not pay it)."""
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class RolloutCheckpoint(CheckpointCallback):
        """``CheckpointCallback`` that saves at rollout boundaries (after the update) every ``every``
        timesteps, so a resumed run restarts exactly where a finished rollout left off."""

        def __init__(self, every: int, save_path: str, save_vecnormalize: bool) -> None:
            super().__init__(1, save_path, CHECKPOINT_PREFIX, save_vecnormalize=save_vecnormalize)
            self.every = int(every)
            self.last = -1

        def _init_callback(self) -> None:
            super()._init_callback()
            if self.last < 0:
                self.last = self.num_timesteps

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            if self.num_timesteps - self.last >= self.every:
                self.save_now()

        def save_now(self) -> Path:
            self.last = self.num_timesteps
            path = self._checkpoint_path(extension="zip")
            self.model.save(path)
            venv = self.model.get_vec_normalize_env()
            if self.save_vecnormalize and venv is not None:
                venv.save(self._checkpoint_path("vecnormalize_", extension="pkl"))
            return Path(path)

    class AdversaryEval(BaseCallback):
        """Evaluates the deterministic policy as an adversary in BatchSim episodes (fixed seeds) every
        ``every`` timesteps; logs ``eval/*`` and appends to ``eval.csv``."""

        def __init__(self, cfg: TrainConfig, csv_path: Path) -> None:
            super().__init__()
            self.cfg = cfg
            self.csv_path = csv_path
            self.last = -1
            self.t0 = time.time()
            self.results: list[tuple[int, EvalResult]] = []
            self.best = _best_so_far(csv_path)

        def _init_callback(self) -> None:
            if self.last < 0:
                self.last = self.num_timesteps

        def _on_step(self) -> bool:
            return True

        def _on_rollout_start(self) -> None:
            if self.cfg.eval_every and self.num_timesteps - self.last >= self.cfg.eval_every:
                self.evaluate()

        def _log(self, res: EvalResult, lo: float, hi: float) -> None:
            if getattr(self.model, "_logger", None) is None:  # evaluated before any learn() call
                return
            self.logger.record("eval/capture_rate", res.capture_rate)
            self.logger.record("eval/capture_ci_lo", lo)
            self.logger.record("eval/capture_ci_hi", hi)
            self.logger.record("eval/collision_rate", res.collision_rate)
            self.logger.record("eval/timeout_rate", res.timeout_rate)
            self.logger.record("eval/mean_steps", res.mean_steps)

        def evaluate(self) -> EvalResult:
            self.last = self.num_timesteps
            cfg = self.cfg
            res = evaluate_adversary(
                _policy_for_eval(self.model),
                cfg.scenario,
                cfg.speed_ratio,
                cfg.eval_episodes,
                cfg.eval_seed,
                cfg.horizon,
            )
            self.results.append((self.num_timesteps, res))
            lo, hi = res.capture_ci
            self._log(res, lo, hi)
            if res.capture_rate < self.best:  # the strongest adversary so far (fewest captures)
                self.best = res.capture_rate
                self.model.save(str(self.csv_path.parent / "best_model.zip"))
            new = not self.csv_path.exists()
            with self.csv_path.open("a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(["timesteps", "wall_s", "episodes", "capture_rate", "capture_lo", "capture_hi",
                                "collision_rate", "collision_lo", "collision_hi", "timeout_rate", "mean_steps"])  # fmt: skip
                clo, chi = res.collision_ci
                w.writerow([self.num_timesteps, round(time.time() - self.t0, 2), res.episodes,
                            res.capture_rate, lo, hi, res.collision_rate, clo, chi, res.timeout_rate,
                            res.mean_steps])  # fmt: skip
            return res

    class OutcomeLogger(BaseCallback):
        """Logs the training episodes' capture and collision rates per rollout (``rollout/*``)."""

        def _on_rollout_start(self) -> None:
            self.n = self.cap = self.col = 0

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done and "is_capture" in info:
                    self.n += 1
                    self.cap += info["is_capture"]
                    self.col += info["is_collision"]
            return True

        def _on_rollout_end(self) -> None:
            if self.n:
                self.logger.record("rollout/capture_rate", self.cap / self.n)
                self.logger.record("rollout/collision_rate", self.col / self.n)

    class TqdmProgress(BaseCallback):
        """A tqdm progress bar over the total timesteps (SB3's own needs ``rich`` as well)."""

        def __init__(self, total: int) -> None:
            super().__init__()
            self.total = total
            self.bar: Any = None

        def _on_training_start(self) -> None:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=self.total, initial=self.num_timesteps, unit="step", dynamic_ncols=True)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return RolloutCheckpoint, AdversaryEval, OutcomeLogger, TqdmProgress


def _best_so_far(csv_path: Path) -> float:
    """The lowest capture rate in an existing ``eval.csv`` (a resumed run keeps its best model)."""
    if not csv_path.exists() or not (csv_path.parent / "best_model.zip").exists():
        return math.inf
    try:
        with csv_path.open() as f:
            return min((float(r["capture_rate"]) for r in csv.DictReader(f)), default=math.inf)
    except (OSError, ValueError, KeyError):
        return math.inf


def _policy_for_eval(model: Any) -> Any:
    """The model as an adversary policy; with VecNormalize the observations are normalized first."""
    from navgame.policies.learned import PolicyAdversary

    vn = model.get_vec_normalize_env()
    if vn is None:
        return PolicyAdversary(model, deterministic=True, name="ppo")
    return PolicyAdversary(
        lambda obs: model.predict(vn.normalize_obs(obs), deterministic=True)[0], name="ppo+vecnormalize"
    )


# ---------------------------------------------------------------------------------- run files


def latest_checkpoint(out: str | Path) -> Path | None:
    """The checkpoint with the most timesteps in ``out/checkpoints`` (``None`` if there is none)."""
    d = Path(out) / "checkpoints"
    if not d.is_dir():
        return None
    found = [(int(m.group(1)), p) for p in d.iterdir() if (m := _CKPT_RE.match(p.name))]
    return max(found)[1] if found else None


def start_or_resume(out: Path, resume: bool) -> Path | None:
    """The checkpoint to resume from (``None``: a fresh run), after checking ``resume`` against what ``out``
    holds; creates ``out``. Shared by ``train-adversary`` and ``train-robot``."""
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


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in ("navgame", "stable-baselines3", "torch", "numpy", "numba", "gymnasium", "pettingzoo",
                "supersuit"):  # fmt: skip
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    try:
        here = Path(__file__).resolve().parent
        out["git_commit"] = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _write_run_json(out: Path, cfg: TrainConfig, extra: dict[str, Any]) -> None:
    path = out / "config.json"
    data: dict[str, Any] = {}
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError:
            data = {}
    data.update({"config": cfg.to_dict(), "versions": _versions(), **extra})
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True))
    tmp.replace(path)


# ------------------------------------------------------------------------------------ training


def train(
    cfg: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> Any:
    """Train (or resume) a PPO adversary as ``cfg`` says; writes the run files into ``out``; returns the model."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    out = Path(out)
    ckpt_dir = out / "checkpoints"

    # 1. where do we start: a fresh run or the latest checkpoint
    ckpt = start_or_resume(out, resume)

    # 2. environments
    env = make_env(cfg)
    num_envs = env.num_envs
    rollout = cfg.n_steps * num_envs
    if cfg.normalize:
        if ckpt is not None:
            vn_path = ckpt_dir / f"{CHECKPOINT_PREFIX}_vecnormalize_{ckpt.name.split('_')[-2]}_steps.pkl"
            if not vn_path.exists():
                raise FileNotFoundError(f"--resume: VecNormalize statistics {str(vn_path)!r} are missing")
            env = VecNormalize.load(str(vn_path), env)
        else:
            env = VecNormalize(env, gamma=cfg.gamma)

    # 3. the model: PPO with a small MLP shared by every obstacle
    policy_kwargs = {
        "net_arch": list(cfg.net_arch),
        "activation_fn": torch.nn.Tanh if cfg.activation == "tanh" else torch.nn.ReLU,
        "log_std_init": cfg.log_std_init,
    }
    batch = min(cfg.batch_size, rollout)
    if ckpt is None:
        set_random_seed(cfg.seed)
        if cfg.path == "native":
            env.seed(cfg.seed)  # (SuperSuit's env was seeded through reset(seed=...) in make_env)
        model = PPO(
            "MlpPolicy",
            env,
            n_steps=cfg.n_steps,
            batch_size=batch,
            n_epochs=cfg.n_epochs,
            learning_rate=cfg.learning_rate,
            gamma=cfg.gamma,
            gae_lambda=cfg.gae_lambda,
            clip_range=cfg.clip_range,
            ent_coef=cfg.ent_coef,
            vf_coef=cfg.vf_coef,
            max_grad_norm=cfg.max_grad_norm,
            policy_kwargs=policy_kwargs,
            tensorboard_log=str(out / "tb"),
            device="cpu",
            verbose=verbose,
        )
        history: list[dict[str, Any]] = []
    else:
        model = PPO.load(str(ckpt), env=env, device="cpu", tensorboard_log=str(out / "tb"))
        if model.n_steps != cfg.n_steps or model.n_envs != num_envs:
            raise ValueError(
                f"checkpoint {ckpt.name} was trained with n_steps={model.n_steps}, {model.n_envs} envs; the "
                f"config asks for n_steps={cfg.n_steps}, {num_envs} envs: resume with the run's own config"
            )
        # fresh, reproducible randomness after the resume point (episode seeds continue past those used)
        set_random_seed(cfg.seed + model.num_timesteps)
        if cfg.path == "native":
            env.seed(cfg.seed)
            env.unwrapped.skip_episodes(model.num_timesteps + cfg.n_worlds)
        try:
            prev = json.loads((out / "config.json").read_text()).get("history", [])
        except (OSError, json.JSONDecodeError):
            prev = []
        history = list(prev)
    start = int(model.num_timesteps)
    history.append({"command": command or "train()", "start_timesteps": start, "time": time.ctime()})
    _write_run_json(
        out,
        cfg,
        {
            "command": history[0]["command"],
            "history": history,
            "num_envs": num_envs,
            "rollout_timesteps": rollout,
            "planned_timesteps": math.ceil(cfg.timesteps / rollout) * rollout,
        },
    )

    # 4. callbacks: checkpoints, evaluation as an adversary, outcome rates, progress bar
    RolloutCheckpoint, AdversaryEval, OutcomeLogger, TqdmProgress = _callbacks()
    ckpt_cb = RolloutCheckpoint(cfg.checkpoint_every, str(ckpt_dir), save_vecnormalize=cfg.normalize)
    eval_cb = AdversaryEval(cfg, out / "eval.csv")
    callbacks: list[Any] = [ckpt_cb, eval_cb, OutcomeLogger()]
    use_rich = progress and importlib.util.find_spec("rich") is not None
    if progress and not use_rich:
        callbacks.append(TqdmProgress(math.ceil(cfg.timesteps / rollout) * rollout))

    # 5. learn (continues the timestep count on resume; stops at the first rollout boundary >= timesteps)
    remaining = cfg.timesteps - start
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=ckpt is None,
            tb_log_name="ppo",
            progress_bar=use_rich,
        )
    else:
        print(f"the run in {out} already has {start} >= {cfg.timesteps} timesteps; saving its model")

    # 6. final checkpoint, model, evaluation
    ckpt_cb.model = model
    if latest_checkpoint(out) != ckpt_dir / f"{CHECKPOINT_PREFIX}_{model.num_timesteps}_steps.zip":
        ckpt_cb.save_now()
    model.save(str(out / "model.zip"))
    if cfg.normalize:
        env.save(str(out / "vecnormalize.pkl"))
    eval_cb.model = model
    eval_cb.num_timesteps = model.num_timesteps
    final = eval_cb.evaluate()
    if getattr(model, "_logger", None) is not None:
        model.logger.dump(model.num_timesteps)
    _write_run_json(
        out,
        cfg,
        {"final_timesteps": int(model.num_timesteps), "final_eval": final.to_dict(), "history": history},
    )
    print(f"timesteps {model.num_timesteps}: {final.summary()}  -> {out / 'model.zip'}")
    env.close()
    return model


# ------------------------------------------------------------------------------------- shipping


def ship_model(
    run_dir: str | Path,
    name: str,
    dest: str | Path | None = None,
    model_file: str = "best_model.zip",
    episodes: int = 200,
    seed: int = 2_000_000,
    baseline: str | None = None,
) -> dict[str, Any]:
    """Copy a run's model to ``training/models/NAME.zip`` with ``NAME.json``: the command that trained it, its
    capture rate with a 95 % Wilson interval over ``episodes`` fresh seeds (``seed, seed + 1, ...``, disjoint
    from training and from the evaluation that picked ``best_model.zip``) and the same for ``baseline`` (default:
    the scenario's own adversary) on the same seeds."""
    import shutil

    from navgame.game import scenarios

    run = Path(run_dir)
    meta = json.loads((run / "config.json").read_text())
    cfg = TrainConfig.from_dict(meta["config"], source=str(run / "config.json"))
    src = run / model_file
    if not src.exists():
        raise FileNotFoundError(f"no {model_file} in {str(run)!r}")
    picked_at = None
    if model_file == "best_model.zip" and (run / "eval.csv").exists():
        with (run / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
        best = min(rows, key=lambda r: float(r["capture_rate"]))  # the first row with the lowest rate
        picked_at = int(best["timesteps"])
    dest = Path(dest) if dest is not None else Path(__file__).resolve().parent / "models"
    dest.mkdir(parents=True, exist_ok=True)
    target = dest / f"{name}.zip"
    shutil.copyfile(src, target)
    base_spec = baseline or scenarios.make(cfg.scenario).adversary
    res = evaluate_adversary(f"ppo:{target}", cfg.scenario, cfg.speed_ratio, episodes, seed, cfg.horizon)
    base = evaluate_adversary(base_spec, cfg.scenario, cfg.speed_ratio, episodes, seed, cfg.horizon)
    card = {
        "model": target.name,
        "size_bytes": target.stat().st_size,
        "scenario": cfg.scenario,
        "speed_ratio": cfg.speed_ratio,
        "robot": scenarios.make(cfg.scenario).controller,
        "use": f"adversary='ppo:training/models/{target.name}'",
        "command": meta.get("command"),
        "picked": (
            f"{model_file}: the lowest capture rate of the run's evaluations (eval.csv, seeds {cfg.eval_seed}+, "
            f"{cfg.eval_episodes} episodes), at {picked_at} timesteps"
            if picked_at is not None
            else model_file
        ),
        "picked_at_timesteps": picked_at,
        "final_timesteps": meta.get("final_timesteps"),
        "config": cfg.to_dict(),
        "evaluation": {
            "seed": seed,
            **res.to_dict(),
            "baseline": {"adversary": base_spec, **base.to_dict()},
        },
        "versions": meta.get("versions"),
    }
    target.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    return card


# ------------------------------------------------------------------------------------------ CLI


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``navgame train-adversary`` (flags override ``--config``, which overrides defaults)."""
    p.add_argument("--scenario", default=None, help="scenario name (default swarm4)")
    p.add_argument("--speed-ratio", type=float, default=None, help="v_robot_max / v_obstacle_max (default 3)")
    p.add_argument("--timesteps", type=int, default=None, help="total agent-steps (default 200000)")
    p.add_argument("--out", required=True, help="run directory (model, checkpoints, logs)")
    p.add_argument("--config", default=None, help="TOML file with TrainConfig keys (training/configs/)")
    p.add_argument("--ratios", default=None, help="curriculum: comma-separated speed ratios, e.g. 2,2.5,3")
    p.add_argument("--seed", type=int, default=None, help="seed (default 0)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--path", choices=["native", "supersuit"], default=None, help="env path (default native)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (1 prints the training tables)")
    p.add_argument(
        "--seeds",
        default=None,
        metavar="SPEC",
        help="train one run per seed, e.g. 0-7 or 0,3,5; each run in OUT/seed-S with its own checkpoints and "
        "logs; finished runs (OUT/seed-S/model.zip) are skipped, interrupted ones resume",
    )
    p.add_argument(
        "--backend", choices=["local", "ray"], default="local", help="run --seeds one after another here "
        "(local) or as Ray tasks (ray; pip install -e '.[ray]')"
    )  # fmt: skip
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--jobs", type=int, default=None, help="local Ray CPUs (default: all cores)")


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """defaults < the run's saved config (with --resume) < --config FILE < explicit flags."""
    out = Path(args.out)
    if args.resume and (out / "config.json").exists():
        cfg = TrainConfig.from_json(out / "config.json")
    else:
        cfg = TrainConfig()
    if args.config:
        cfg = TrainConfig.from_dict({**cfg.to_dict(), **_toml_dict(args.config)}, source=args.config)
    flags = {
        "scenario": args.scenario,
        "speed_ratio": args.speed_ratio,
        "timesteps": args.timesteps,
        "ratios": args.ratios,
        "seed": args.seed,
        "path": args.path,
    }
    changes = {k: v for k, v in flags.items() if v is not None}
    return cfg.replace(**changes) if changes else cfg


def _toml_dict(path: str) -> dict[str, Any]:
    """The keys the TOML file sets (validated against TrainConfig)."""
    from training.config import read_toml_table

    full = TrainConfig.from_toml(path)
    return {k: getattr(full, k) for k in read_toml_table(path, TrainConfig.TOML_TABLE)}


def command_line(args: argparse.Namespace) -> str:
    """The canonical command that reruns ``args``."""
    parts = ["navgame train-adversary"]
    for flag in ("scenario", "speed_ratio", "timesteps", "config", "ratios", "seed", "path"):
        v = getattr(args, flag, None)
        if v is not None:
            parts.append(f"--{flag.replace('_', '-')} {v}")
    parts.append(f"--out {args.out}")
    return " ".join(parts)


def parse_seeds(spec: str) -> list[int]:
    """``"0-7"`` -> 0..7, ``"0,3,5"`` -> [0, 3, 5], ``"2-4,9"`` -> [2, 3, 4, 9]."""
    seeds: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            seeds.extend(range(int(lo), int(hi) + 1) if dash else [int(lo)])
        except ValueError:
            raise ValueError(f"bad --seeds {spec!r}: write e.g. 0-7 or 0,3,5") from None
    if not seeds or any(x < 0 for x in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"bad --seeds {spec!r}: non-negative, distinct seeds, e.g. 0-7")
    return seeds


def _train_seed(cfg_dict: dict[str, Any], out: str, command: str) -> str:
    """One seed's run (a Ray task or a local call): trains, or resumes, ``out``; returns the model path."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    cfg = TrainConfig.from_dict(cfg_dict)
    outp = Path(out)
    if (outp / "model.zip").exists():
        return str(outp / "model.zip")
    train(cfg, outp, resume=latest_checkpoint(outp) is not None, progress=False, command=command)
    return str(outp / "model.zip")


def run_seeds(args: argparse.Namespace, cfg: TrainConfig) -> int:
    """``--seeds``: one run per seed in ``OUT/seed-S``, locally in turn or as Ray tasks."""
    seeds = parse_seeds(args.seeds)
    base = Path(args.out)
    base.mkdir(parents=True, exist_ok=True)
    items = []
    for sd in seeds:
        sub = base / f"seed-{sd}"
        cmd = command_line(args).replace(f"--out {args.out}", f"--out {sub}") + f" --seed {sd}"
        items.append((cfg.replace(seed=sd).to_dict(), str(sub), cmd))
    done: dict[int, str] = {}
    if args.backend == "ray":
        from navgame.bench import ray_backend

        ray_backend.map_unordered(
            _train_seed, items, address=args.address, num_cpus=args.jobs,
            on_result=lambda i, path: done.__setitem__(seeds[i], path),
        )  # fmt: skip
    else:
        for i, item in enumerate(items):
            done[seeds[i]] = _train_seed(*item)
            print(f"seed {seeds[i]}: {done[seeds[i]]}")
    for sd in seeds:
        print(f"seed {sd}: {done[sd]}")
    return 0


def run(args: argparse.Namespace) -> int:
    """``navgame train-adversary``."""
    try:
        cfg = config_from_args(args)
    except ConfigError as exc:
        raise ValueError(str(exc)) from exc
    if getattr(args, "seeds", None):
        if args.resume:
            raise ValueError("--seeds resumes interrupted runs by itself; drop --resume")
        return run_seeds(args, cfg)
    if getattr(args, "backend", "local") == "ray":
        raise ValueError("--backend ray runs several seeds: add --seeds, e.g. --seeds 0-7")
    command = command_line(args)
    train(
        cfg,
        args.out,
        resume=args.resume,
        progress=not args.no_progress,
        command=command,
        verbose=args.verbose,
    )
    return 0


COMMAND = Command(
    help="train PPO obstacles against a robot controller",
    add_arguments=add_arguments,
    run=run,
)
