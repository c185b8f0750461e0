"""Train PPO obstacles against the navigation-function robot: ``navgame train-adversary``.

A CleanRL-style script: the hyperparameters (:class:`TrainConfig`, loadable from TOML with ``--config``, saved
with the run), the environment (:func:`make_env`), then :func:`train` top to bottom. PPO's construction, the
learn loop with checkpoints, the run files and the evaluation are the training core's (:mod:`training.ppo`,
:mod:`training.runs`, :mod:`training.callbacks`, :mod:`training.evaluate`), shared with ``navgame train-robot``.

The game (see :mod:`navgame.envs.vec` for the tables)
------------------------------------------------

* **Agents**: every obstacle of every world, one shared policy (parameter sharing). The robot runs the
  scenario's controller (the navigation function), which is what we red-team.
* **Observation** of obstacle ``i`` (:mod:`navgame.sim.observations`): ego-centric and scale-free: own position, robot and
  target relative to it, the other obstacles relative to it (cyclic order), the robot's velocity over its cap,
  radii over ``rho0``, ``1 / speed_ratio``, the time fraction.
* **Action**: a velocity in ``[-1, 1]^n`` times the obstacle speed cap (norm capped); the simulator keeps the
  obstacles valid (they slide rather than touch) whatever they ask for. With ``base`` (``--base SPEC``), a
  correction of a scripted strategy instead (below).
* **Reward** (zero-sum around capture): ``-1`` when the robot captures the target, ``+collision_reward`` when
  it collides (default 1, the negative of the robot's -1), ``0`` on timeout; plus the switchable
  potential-based shaping ``reward_shaping * (phi_t - phi_{t-1})`` (``reward_shaping = 0`` turns it off). The
  shaping telescopes over an episode, so it only densifies the signal: obstacles are paid for keeping the robot
  where the navigation function is high (far from the target, close to obstacles).

Residual adversaries (``--base SPEC --residual-scale S``)
--------------------------------------------------------

Residual policy learning (Silver et al. 2018, Johannink et al. 2019): the policy learns a correction to a
scripted adversary, its *base* (e.g. ``switch``, ``cage``, ``widecup`` of :mod:`navgame.policies.redteam`), so
it starts at the best scripted strategy and can only improve on it. Obstacle ``i`` moves at
``clip_norm(clip_norm(base_i) + S * a_i * v, v)``, ``v`` its world's speed cap (so the per-world ratios of
``ratio_range`` apply to base and residual alike), and observes the base's velocity over ``v`` besides the
usual observation (:mod:`navgame.policies.learned`). The fresh policy's action-mean layer is zero and its
``log_std_init`` defaults to ``-1.5``: the untrained deterministic policy *is* the base. The model stores
``{"base": SPEC, "scale": S}`` (``model.navgame_residual``) in its zip (checkpoints, ``model.zip``,
``best_model.zip``), so ``ppo:DIR/model.zip`` plays base plus residual with nothing else given. ``base``
excludes ``imitate`` (there is nothing to clone) and needs the native path. ``--residual-gate`` (a portfolio
base) makes the correction act only in the worlds where no member of the portfolio blocks the robot on its
forecast (``"gate": true`` is stored too): where the portfolio has a block it plays alone, as forecast.

Outputs in ``--out DIR`` (besides the run files of :mod:`training.runs`)
------------------------------------------------------------------------

==========================  ==================================================================================
``model.zip``               the final policy; use it as ``adversary="ppo:DIR/model.zip"``
``tb/``                     TensorBoard logs (``tensorboard --logdir DIR/tb``)
``eval.csv``                capture / collision / timeout rates of the deterministic policy, with 95 % Wilson
                            intervals, every ``eval_every`` timesteps and at the end
``best_model.zip``          the evaluated policy with the lowest capture rate (the deterministic policy's
                            strength is not monotone in training time)
==========================  ==================================================================================

Budgets: ``num_envs = n_worlds * m`` agent slots, a rollout is ``n_steps * num_envs`` timesteps and a run
stops at the first rollout boundary at or past ``timesteps`` (:mod:`training.ppo`). ``--resume`` reruns with
the same ``--out`` and continues from the latest checkpoint (model, optimizer state, VecNormalize statistics,
timestep count) up to the same total; the environments start fresh episodes.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.vec_env import VecMonitor

from navgame.cli import Command
from navgame.envs import pettingzoo as pz
from navgame.envs.batch import LogUniform
from navgame.envs.concat import supersuit_vec_env
from navgame.envs.vec import ObstacleVecEnv
from navgame.game import scenarios
from navgame.policies.learned import (
    RESIDUAL_ATTR,
    PolicyAdversary,
    residual_gated,
    residual_of,
)
from training import commands, ppo, runs
from training.adversary_config import TrainConfig
from training.callbacks import PeriodicEval
from training.evaluate import evaluate_adversary
from training.imitation import clone, collect_demonstrations
from training.runs import INTERRUPTED_OUTSIDE_LEARN
from training.trainer import Trainer

__all__ = [
    "make_env",
    "make_residual",
    "AdversaryTrainer",
    "TRAINER",
    "train",
    "ship_model",
    "train_seed",
    "add_arguments",
    "run",
    "COMMAND",
]


# -------------------------------------------------------------------------------- environments


def make_env(cfg: TrainConfig) -> Any:
    """The training VecEnv (wrapped in ``VecMonitor``) for ``cfg.path``.

    ``native``: :class:`navgame.envs.vec.ObstacleVecEnv` over one BatchSim of ``n_worlds`` worlds.
    ``supersuit``: ``navgame.envs.pettingzoo.parallel_env`` (obstacles as agents) through
    ``ss.pettingzoo_env_to_vec_env_v1`` and ``ss.concat_vec_envs_v1(..., base_class="stable_baselines3")``,
    ``n_worlds`` copies, seeded through the env's ``reset(seed=...)`` (SuperSuit's ConcatVecEnv has no
    ``seed()``, so ``PPO(seed=...)`` would raise AttributeError there).
    """

    if cfg.path == "native":
        venv: Any = ObstacleVecEnv(
            cfg.scenario,
            n_worlds=cfg.n_worlds,
            speed_ratio=cfg.speed_ratio,
            speed_ratios=ratio_spec(cfg),
            controller=cfg.robot,
            reward_shaping=cfg.reward_shaping,
            collision_reward=cfg.collision_reward,
            distance_shaping=cfg.distance_shaping,
            seed=cfg.seed,
            overrides=cfg.scenario_overrides(),
            base=cfg.base,
            residual_scale=cfg.residual_scale,
            residual_gate=cfg.residual_gate,
            block_reward=cfg.block_reward,
        )
        return VecMonitor(venv, info_keywords=("is_capture", "is_collision"))

    return VecMonitor(supersuit_vec_env(_parallel_env(cfg), n_copies=cfg.n_worlds, seed=cfg.seed))


def ratio_spec(cfg: TrainConfig) -> Any:
    """The VecEnv's ratio spec: the log-uniform range, the curriculum list, or None."""

    if cfg.ratio_range is not None:
        if cfg.speed_ratios is not None:
            raise ValueError("pass ratios (a list) or ratio_range (lo, hi), not both")
        return LogUniform(float(cfg.ratio_range[0]), float(cfg.ratio_range[1]))
    return cfg.speed_ratios


def _parallel_env(cfg: TrainConfig) -> Any:
    """``navgame.envs.pettingzoo.parallel_env`` with the obstacles as agents and the config's game settings."""
    if (cfg.speed_ratios is not None or cfg.ratio_range is not None or cfg.robot is not None or cfg.base is not None
            or cfg.distance_shaping):  # fmt: skip
        raise ValueError("--ratios, --ratio-range, --robot, --base and distance_shaping need --path native")
    return pz.parallel_env(
        scenario=cfg.scenario,
        speed_ratio=cfg.speed_ratio,
        robot_agent=False,
        reward_shaping=cfg.reward_shaping,
        collision_reward=cfg.collision_reward,
        **cfg.scenario_overrides(),
    )


def eval_policy(model: Any) -> Any:
    """The model as a deterministic adversary policy (a residual one on the model's base); with VecNormalize
    the observations are normalized first."""

    vn = model.get_vec_normalize_env()
    if vn is None:
        return PolicyAdversary(model, deterministic=True, name="ppo")
    res = residual_of(model)
    return PolicyAdversary(
        lambda obs: model.predict(vn.normalize_obs(obs), deterministic=True)[0],
        name="ppo+vecnormalize",
        base=None if res is None else res[0],
        residual_scale=None if res is None else res[1],
        gate=residual_gated(model),
    )


def make_residual(model: Any, cfg: TrainConfig, fresh: bool) -> None:
    """Mark ``model`` as a residual on ``cfg.base`` (``model.navgame_residual``, saved in its zip); a ``fresh``
    model's action-mean layer is zeroed, so its deterministic action is 0 and it plays the base exactly."""

    assert cfg.base is not None
    info: dict[str, Any] = {"base": cfg.base, "scale": float(cfg.residual_scale)}
    if cfg.residual_gate:
        info["gate"] = True
    setattr(model, RESIDUAL_ATTR, info)
    if fresh:
        with torch.no_grad():
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()


# ------------------------------------------------------------------------------------ training


class AdversaryTrainer(Trainer):
    """``navgame train-adversary``: the obstacles learn (:class:`training.trainer.Trainer`, this side's hooks)."""

    command = "train-adversary"
    config = TrainConfig
    config_help = "TOML file with TrainConfig keys (training/configs/)"
    out_help = "run directory (model, checkpoints, logs)"
    seed_table_title = (
        "final evaluation of each seed's model (the robot's capture rate against it; lower is stronger):"
    )

    def make_env(self, cfg: TrainConfig, ckpt: Path | None) -> Any:
        """:func:`make_env`, in VecNormalize (statistics continued from ``ckpt``) with ``normalize``."""
        env = make_env(cfg)
        return ppo.normalize(env, ckpt, cfg.gamma) if cfg.normalize else env

    def seed_env(self, cfg: TrainConfig) -> bool:
        return cfg.path == "native"

    def prepare(self, model: Any, cfg: TrainConfig, fresh: bool) -> None:
        """A fresh model clones ``imitate``; with ``base`` the model is marked (and a fresh one zeroed) as a
        residual on it."""
        if cfg.imitate and fresh:
            warm_start(model, cfg)
        if cfg.base is not None:
            make_residual(model, cfg, fresh=fresh)

    def callbacks(self, cfg: TrainConfig, out: Path) -> list[Any]:
        """The deterministic policy evaluated as an adversary every ``eval_every`` timesteps (``eval.csv``,
        ``best_model.zip``)."""

        def evaluate(m: Any) -> Any:
            return evaluate_adversary(
                eval_policy(m),
                cfg.scenario,
                cfg.speed_ratio,
                cfg.eval_episodes,
                cfg.eval_seed,
                cfg.horizon,
                robot=cfg.robot,
            )

        return [PeriodicEval(evaluate, cfg.eval_every, out / "eval.csv")]

    def after_learn(
        self, model: Any, cfg: TrainConfig, out: Path, env: Any, callbacks: list[Any]
    ) -> dict[str, Any]:
        """The VecNormalize statistics saved, the final model evaluated (printed, and in the run file)."""
        if cfg.normalize:
            env.save(str(out / "vecnormalize.pkl"))
        final = callbacks[0].evaluate_now(model)
        if getattr(model, "_logger", None) is not None:
            model.logger.dump(model.num_timesteps)
        print(f"timesteps {model.num_timesteps}: {final.summary()}  -> {out / 'model.zip'}")
        return {"final_eval": final.to_dict()}

    def check(self, cfg: TrainConfig) -> None:
        scenarios.make(cfg.scenario)  # an unknown scenario fails here, before --out is created

    def seed_counts(self, meta: dict[str, Any]) -> tuple[int, int]:
        ev = meta.get("final_eval") or {}
        return int(ev.get("captures", 0)), int(ev.get("episodes", 0))


TRAINER = AdversaryTrainer()


def train(
    cfg: TrainConfig,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    command: str | None = None,
    verbose: int = 0,
) -> Any:
    """Train (or resume) a PPO adversary as ``cfg`` says; writes the run files into ``out``; returns the model
    (:meth:`training.trainer.Trainer.train`)."""
    return TRAINER.train(cfg, out, resume=resume, progress=progress, command=command, verbose=verbose)


def warm_start(model: Any, cfg: TrainConfig) -> None:
    """Behaviour-clone ``cfg.imitate`` into the fresh policy (demonstrations on their own episode seeds)."""

    if cfg.normalize:
        raise ValueError("imitate needs normalize = false (the demonstrations are raw observations)")
    assert cfg.imitate is not None
    demo_env = ObstacleVecEnv(
        cfg.scenario,
        n_worlds=cfg.n_worlds,
        speed_ratio=cfg.speed_ratio,
        ratios=ratio_spec(cfg),
        controller=cfg.robot,
        seed=cfg.seed + 7_919,
        overrides=cfg.scenario_overrides(),
    )
    obs, act = collect_demonstrations(demo_env, cfg.imitate, cfg.imitate_samples)
    before, after = clone(model, obs, act, cfg.imitate_epochs, seed=cfg.seed)
    print(f"warm start: cloned {cfg.imitate!r} from {len(obs)} pairs, action MSE {before:.3f} -> {after:.3f}")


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

    run = Path(run_dir)
    meta = json.loads((run / "config.json").read_text())
    cfg = TrainConfig.from_json(run / "config.json")
    src = run / model_file
    if not src.exists():
        raise FileNotFoundError(f"no {model_file} in {str(run)!r}")
    picked_at = None
    if model_file == "best_model.zip" and (run / "eval.csv").exists():
        with (run / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
        best = min(rows, key=lambda r: float(r["capture_rate"]))  # the first row with the lowest rate
        picked_at = int(best["timesteps"])
    target = (Path(dest) if dest is not None else Path(__file__).resolve().parent / "models") / f"{name}.zip"
    sc = scenarios.make(cfg.scenario)
    base_spec = baseline or cfg.base or cfg.imitate or sc.adversary
    robot = cfg.robot or sc.controller
    res = evaluate_adversary(
        f"ppo:{src}", cfg.scenario, cfg.speed_ratio, episodes, seed, cfg.horizon, robot=robot
    )
    base = evaluate_adversary(
        base_spec, cfg.scenario, cfg.speed_ratio, episodes, seed, cfg.horizon, robot=robot
    )
    card = {
        "scenario": cfg.scenario,
        "speed_ratio": cfg.speed_ratio,
        "robot": robot,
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
        "evaluation": {"seed": seed, **res.to_dict(), "baseline": {"adversary": base_spec, **base.to_dict()}},
        "versions": meta.get("versions"),
    }
    return runs.ship_model(src, target, card)


# ------------------------------------------------------------------------------------------ CLI

add_arguments = TRAINER.add_arguments
config_from_args = TRAINER.config_from_args
command_line = TRAINER.command_line
train_seed = TRAINER.train_seed
run = TRAINER.run


COMMAND = Command(
    help=commands.TRAIN_ADVERSARY.help,
    add_arguments=add_arguments,
    run=run,
    interrupted=INTERRUPTED_OUTSIDE_LEARN,
    simulates=True,
)
