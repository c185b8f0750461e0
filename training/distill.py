"""Distil the red team's search into one joint policy by DAgger: ``navgame distill``.

The student is a joint adversary (:mod:`navgame.policies.joint`: one network over the whole world, equivariant
to relabelling the obstacles, any obstacle count up to its slots). The teacher is a white-box search
(default ``portfolio_snare``): from any state it forecasts its members on exact copies of the game and plays
the one that blocks the robot.

Each round (DAgger, Ross et al. 2011, labelled along re-plans):

1. batches of ``worlds`` games, each batch one scenario and one robot of the mixes, each world its own speed
   ratio drawn log-uniformly from ``ratio_range``, from training starts (never the benchmark's held-out ones);
2. the teacher plays every step of every world (its plans and re-plans are its own), and each world executes
   the **student's** command instead with probability ``1 - beta_decay ** round`` per step (DAgger's mixture: round 0 is the teacher alone, later rounds visit the states the
   student's mistakes lead to); every ``label_every``-th state is a label: the teacher's command as the
   simulator executes it (norm-clipped to the cap), over the cap
   (:func:`navgame.policies.adversaries.command_over_cap`), in the joint frame
   (:func:`navgame.policies.joint.joint_targets`). The teacher labels along its own re-plans, so it is paid
   once per episode, not once per label;
3. the aggregated labels of all rounds train the student's mean action (weighted squared error over the
   present obstacles; labels of games the teacher did not block weigh ``capture_weight``, a game's first states
   more: :func:`early_weights`), a tenth of each
   round's labels held out for the imitation error (never trained on, in any round);
4. the student alone is evaluated on evaluation starts (``eval_seed``, disjoint from training and from the
   benchmark's 777) against every robot of the mix: capture rates per cell.

``DIR/rounds.csv`` and TensorBoard (``DIR/tb``) have, per round: labels, the block rate of the mixed
rollouts, the imitation error before and after training, the student's capture rates. Each finished round is kept (``DIR/round-R/model.zip`` and its labels ``DIR/round-R/labels.npz``); ``--resume`` goes on
after the last one. ``DIR/model.zip`` is the last round's student, playable as ``ppo:DIR/model.zip``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from navgame import provenance
from navgame.bench.files import check_writable
from navgame.cli import Command
from navgame.game.rollout import rollout
from navgame.game.scenarios import make
from navgame.policies.joint import (
    JOINT_ATTR,
    JointAdversary,
    check_action,
    joint_obs_dim,
)
from navgame.policies.joint_net import JointPolicy, fast_actions
from navgame.sim import CAPTURE
from training import commands, runs
from training.config import ConfigError, ConfigIO, add_field_flags, flag_changes
from training.teacher import Labels, fits, teacher_labels

__all__ = [
    "DistillConfig",
    "Labels",
    "bar_separated",
    "fits",
    "new_student",
    "teacher_labels",
    "fit",
    "early_weights",
    "evaluate_student",
    "distill",
]


@dataclass
class DistillConfig(ConfigIO):
    """``navgame distill``'s settings: each field is a flag (``--teacher``) and a TOML key (``teacher``), its
    docstring the flag's help (:func:`training.config.add_field_flags`). The defaults are the shipped
    distilled model's run (``training/models/redteam_joint_distilled.json``)."""

    TOML_TABLE = "distill"
    RESUME_FREE = ("rounds",)

    teacher: str = "portfolio_snare"
    """The search to imitate (an adversary spec that needs no training)."""
    scenarios: str = "swarm4|fig4|random:m=3|random:m=6"
    """'|'-separated scenarios of the mix."""
    robots: str = "navfn:k=2|navfn:k=10|navfn:k=1000|ppo:baselines/models/ppo_robot_swarm4.zip"
    """'|'-separated robot controllers of the mix (one that does not fit a scenario is skipped there)."""
    ratio_range: list[float] = field(default_factory=lambda: [1.0, 8.0])
    """Speed ratios v_robot / v_obstacle, log-uniform per world."""
    horizon: int = 1200
    """Steps per episode."""
    worlds: int = 32
    """Games per batch."""
    batches: int = 12
    """Batches per round."""
    rounds: int = 9
    """DAgger rounds (round 0: the teacher alone)."""
    beta_decay: float = 0.5
    """Round r executes the teacher's command with probability beta_decay ** r."""
    label_every: int = 3
    """Label every this many teacher steps."""
    capture_weight: float = 0.3
    """Weight of labels from games the teacher did not block."""
    early_weight: float = 3.0
    """Extra weight of a game's first states: 1 + early_weight exp(-step / early_steps)."""
    early_steps: float = 100.0
    """The time scale (steps) of early_weight."""
    epochs: int = 10
    """Passes over the aggregated labels per round."""
    max_updates: int = 4000
    """At most this many gradient steps per round (0: no limit)."""
    batch_size: int = 512
    """Labels per gradient step."""
    lr: float = 1e-3
    """Adam learning rate."""
    width: int = 64
    """Token width."""
    layers: int = 2
    """Deep-set layers."""
    slots: int = 8
    """Obstacle slots (the most obstacles the policy plays)."""
    action: str = "velocity"
    """How the student's actions are read: 'velocity' (over the cap) or 'reference' (a point each obstacle heads
    for: navgame.policies.joint)."""
    seed: int = 0
    """Seed: training starts (100 + seed) * 1e6 + i, network initialisation."""
    eval_speed_ratios: list[float] = field(default_factory=lambda: [2.82842712475, 4.0, 5.65685424949])
    """Speed ratios of the per-round evaluation."""
    eval_episodes: int = 16
    """Evaluation starts per cell (base seed eval_seed)."""
    eval_seed: int = 555
    """Base seed of the evaluation starts (not the benchmark's 777)."""
    eval_scenarios: str = "swarm4|fig4"
    """'|'-separated scenarios of the per-round evaluation."""

    @classmethod
    def check_types(cls, kw: dict[str, Any], source: str) -> None:
        rr = kw.get("ratio_range")
        if rr is not None and (len(rr) != 2 or not 0 < rr[0] <= rr[1] or not math.isfinite(rr[1])):
            raise ConfigError(f"{source}: ratio_range must be two ratios 0 < low <= high, got {rr!r}")
        if "action" in kw:
            try:
                check_action(kw["action"])
            except ValueError as e:
                raise ConfigError(f"{source}: {e}") from None
        for key in ("worlds", "batches", "rounds", "label_every", "epochs", "batch_size", "slots", "width"):
            if key in kw and kw[key] < 1:
                raise ConfigError(f"{source}: {key} must be >= 1, got {kw[key]!r}")


def bar_separated(s: str) -> list[str]:
    """The specs of a "|"-separated list (specs hold commas and colons; training.config.split_specs
    splits a comma-separated one)."""
    return [x.strip() for x in str(s).split("|") if x.strip()]


class _Spaces(DummyVecEnv):
    """A VecEnv that only carries the joint spaces, to build or load a student outside a game."""

    def __init__(self, n: int, slots: int) -> None:
        obs = spaces.Box(-np.inf, np.inf, (joint_obs_dim(n, slots),), np.float32)
        act = spaces.Box(-1.0, 1.0, (slots * n,), np.float32)

        class _Env(gym.Env):  # never stepped
            observation_space, action_space, render_mode = obs, act, None

        super().__init__([_Env])


def new_student(cfg: DistillConfig, n: int = 2) -> PPO:
    """A fresh joint student (an SB3 PPO model on :class:`JointPolicy`, so PPO can go on training it)."""
    torch.manual_seed(cfg.seed)
    kw = {"n": n, "slots": cfg.slots, "width": cfg.width, "layers": cfg.layers}
    model = PPO(JointPolicy, _Spaces(n, cfg.slots), policy_kwargs=kw, seed=cfg.seed, device="cpu", verbose=0)
    setattr(model, JOINT_ATTR, {"slots": cfg.slots, "n": n, "action": cfg.action})
    return model


def _loss(
    model: PPO, obs: torch.Tensor, act: torch.Tensor, present: torch.Tensor, w: torch.Tensor
) -> torch.Tensor:
    dist: Any = model.policy.get_distribution(obs).distribution  # a diagonal Gaussian's Normal
    mean = dist.mean.reshape(act.shape)
    err = ((mean - act) ** 2).sum(-1) * present  # (N, slots)
    return (err.sum(-1) * w).sum() / (present.sum(-1) * w).sum().clamp_min(1e-12)


def fit(
    model: PPO,
    data: Labels,
    epochs: int,
    batch_size: int,
    lr: float,
    seed: int,
    max_updates: int = 0,
    held: np.ndarray | None = None,
) -> tuple[float, float]:
    """Train the student's mean action on ``data`` for ``epochs`` passes or ``max_updates`` gradient steps,
    whichever ends first (0: no limit), never on the rows ``held`` ((N,) bool; default a random tenth); the
    error on those rows before and after."""
    rng = np.random.default_rng(seed)
    N = data.obs.shape[0]
    if held is None:
        held = np.zeros(N, bool)
        held[rng.permutation(N)[: max(1, N // 10)]] = True
    val, tr = np.flatnonzero(held), np.flatnonzero(~held)
    t = {f: torch.as_tensor(getattr(data, f)) for f in ("obs", "act", "present", "weight")}
    t["present"] = t["present"].float()

    def held_out() -> float:
        with torch.no_grad():
            return float(_loss(model, *(t[f][val] for f in ("obs", "act", "present", "weight"))))

    pol = model.policy
    pol.set_training_mode(True)
    opt = torch.optim.Adam(pol.parameters(), lr=lr)
    before = held_out()
    updates = 0
    for _ in range(epochs):
        if max_updates and updates >= max_updates:
            break
        rng.shuffle(tr)
        for i in range(0, tr.size, batch_size):
            if max_updates and updates >= max_updates:
                break
            updates += 1
            idx = tr[i : i + batch_size]
            loss = _loss(model, *(t[f][idx] for f in ("obs", "act", "present", "weight")))
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(pol.parameters(), 1.0)
            opt.step()
    pol.set_training_mode(False)
    return before, held_out()


def evaluate_student(cfg: DistillConfig, model: PPO) -> dict[str, float]:
    """Capture rates of the student alone per (scenario, robot, ratio) cell on the evaluation starts."""
    adv = JointAdversary(model, name="student", actions=fast_actions(model))
    seeds = cfg.eval_seed * 1_000_000 + np.arange(cfg.eval_episodes)
    out: dict[str, float] = {}
    for s in bar_separated(cfg.eval_scenarios):
        for robot in bar_separated(cfg.robots):
            for ratio in cfg.eval_speed_ratios:
                scen = make(s, speed_ratio=ratio, horizon=cfg.horizon)
                if not fits(scen, robot):
                    continue
                ep = rollout(scen, robot, adv, seeds)
                out[f"{s}/{robot}/{ratio:.3g}"] = float(np.mean(ep.outcome == CAPTURE))
    return out


def early_weights(obs: np.ndarray, cfg: DistillConfig, n: int = 2) -> np.ndarray:
    """``1 + early_weight exp(-step / early_steps)`` per label, the step read off the observation's time: a
    game's first states decide where the obstacles go (a formation assembles from them) and are one label
    in hundreds."""
    step = obs[:, 4 * n + 2].astype(np.float64) * cfg.horizon
    return (1.0 + cfg.early_weight * np.exp(-step / cfg.early_steps)).astype(np.float32)


def _held_out(cfg: DistillConfig, rnd: int, n: int) -> np.ndarray:
    """Round ``rnd``'s held-out labels ((n,) bool, a tenth), the same in every later round."""
    return np.random.default_rng([cfg.seed, rnd, 7]).random(n) < 0.1


def _rounds_done(out: Path) -> int:
    r = 0
    while (out / f"round-{r}" / "model.zip").is_file() and (out / f"round-{r}" / "labels.npz").is_file():
        r += 1
    return r


def distill(cfg: DistillConfig, out: Path, resume: bool = False, command: str = "") -> PPO:
    """Run the rounds (module docstring) into ``out``; with ``resume``, after the last finished one."""
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    done = _rounds_done(out) if resume else 0
    if not resume and _rounds_done(out):
        raise FileExistsError(f"{str(out)!r} holds a distillation run; add --resume or choose a new --out")
    scen_names = bar_separated(cfg.scenarios)
    robots = bar_separated(cfg.robots)
    pairs = []
    for s in scen_names:
        scen = make(s, horizon=cfg.horizon)
        pairs += [(s, r) for r in robots if fits(scen, r)]
    if not pairs:
        raise ValueError("no robot of --robots fits any scenario of --scenarios")
    model = PPO.load(out / f"round-{done - 1}" / "model.zip", device="cpu") if done else new_student(cfg)
    parts = [Labels.load(out / f"round-{r}" / "labels.npz") for r in range(done)]
    meta_path = out / "config.json"
    meta = json.loads(meta_path.read_text()) if resume and meta_path.is_file() else {}
    meta.update(config=cfg.to_dict(), versions=provenance.versions(), pairs=pairs)
    meta.setdefault("history", []).append({"command": command, "from_round": done, "time": time.ctime()})
    meta_path.write_text(json.dumps(meta, indent=2))
    from torch.utils.tensorboard import SummaryWriter

    tb = SummaryWriter(str(out / "tb"))
    lo, hi = math.log(cfg.ratio_range[0]), math.log(cfg.ratio_range[1])
    for rnd in range(done, cfg.rounds):
        t0 = time.time()
        student = JointAdversary(model, name="student", actions=fast_actions(model)) if rnd else None
        rng = np.random.default_rng([cfg.seed, rnd])
        got, blocked_all = [], []
        for b in range(cfg.batches):
            s, robot = pairs[(rnd * cfg.batches + b) % len(pairs)]
            seeds = (
                (100 + cfg.seed) * 1_000_000 + (rnd * cfg.batches + b) * cfg.worlds + np.arange(cfg.worlds)
            )
            ratios = np.exp(rng.uniform(lo, hi, cfg.worlds))
            lab, blocked = teacher_labels(
                make(s, horizon=cfg.horizon),
                robot,
                cfg.teacher,
                seeds,
                ratios,
                student,
                cfg.beta_decay**rnd,
                cfg.slots,
                cfg.label_every,
                cfg.capture_weight,
                rng,
                cfg.action,
            )
            got.append(lab)
            blocked_all.append(blocked)
        labels = Labels.concat(got)
        parts.append(labels)
        label_s = time.time() - t0
        # each round's held-out tenth is fixed once, so no round trains on an earlier round's held-out labels
        held = np.concatenate([_held_out(cfg, r, p.obs.shape[0]) for r, p in enumerate(parts)])
        data = Labels.concat(parts)
        data.weight = data.weight * early_weights(data.obs, cfg)
        before, after = fit(
            model, data, cfg.epochs, cfg.batch_size, cfg.lr, cfg.seed + rnd, cfg.max_updates, held
        )
        rates = evaluate_student(cfg, model)
        rdir = out / f"round-{rnd}"
        rdir.mkdir(exist_ok=True)
        labels.save(rdir / "labels.npz")
        model.save(rdir / "model.zip")
        model.save(out / "model.zip")
        row = {
            "round": rnd,
            "labels": labels.obs.shape[0],
            "labels_total": sum(p.obs.shape[0] for p in parts),
            "rollout_block_rate": float(np.mean(np.concatenate(blocked_all))),
            "mse_before": before,
            "mse_after": after,
            "student_capture_rate": float(np.mean(list(rates.values()))) if rates else math.nan,
            "label_s": round(label_s, 1),
            "round_s": round(time.time() - t0, 1),
        }
        for key, v in row.items():
            if key != "round":
                tb.add_scalar(f"distill/{key}", v, rnd)
        for key, v in rates.items():
            tb.add_scalar(f"capture/{key}", v, rnd)
        tb.flush()
        new = not (out / "rounds.csv").is_file()
        with open(out / "rounds.csv", "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=[*row, *sorted(rates)])
            if new:
                w.writeheader()
            w.writerow({**row, **rates})
        print(
            f"round {rnd}: {row['labels']} labels ({row['labels_total']} in all), mixed rollouts block "
            f"{row['rollout_block_rate']:.2f}, imitation error {before:.4f} -> {after:.4f}, student capture "
            f"rate {row['student_capture_rate']:.3f} ({row['round_s']:.0f} s)",
            flush=True,
        )
    tb.close()
    return model


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="a TOML file of the settings below (flags override it)")
    p.add_argument("--out", required=True, help="the run directory")
    p.add_argument("--resume", action="store_true", help="go on after the last finished round in --out")
    add_field_flags(p, DistillConfig)


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    check_writable(out)
    cfg = DistillConfig.for_run(out, args.resume, args.config, flag_changes(args, DistillConfig))
    flags = ("config", *DistillConfig.field_names())
    distill(cfg, out, args.resume, command=runs.command_line("distill", args, flags))
    print(f"student: {out / 'model.zip'} (play it as ppo:{out / 'model.zip'})")
    return 0


COMMAND = Command(
    help=commands.DISTILL.help,
    add_arguments=add_arguments,
    run=run,
    interrupted="interrupted; the finished rounds are kept: rerun the command with --resume",
    simulates=True,
)
