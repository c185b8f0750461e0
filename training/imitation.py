"""Warm start by imitation: behaviour cloning of a scripted adversary (or, for learned robots, the navigation
function) into a PPO policy before PPO trains it.

PPO from scratch against a strong robot rarely finds the coordinated behaviours the red team's scripted
strategies encode (interception, target guarding): the reward is sparse and most random policies never block.
Cloning the strongest scripted strategy first gives PPO a policy that already blocks, which it then improves as
a best response: the learned adversary starts where the scripted one ends.

The teacher acts in a batch of worlds of the training game (its own episode seeds, disjoint from training's);
its velocities as the simulator executes them (norm-clipped to each world's speed cap), over the cap, are
the targets of the policy's mean action (mean squared
error, Adam). The value network is left to PPO.

A robot's teacher is the navigation function's saturated law held over each step, ``u = -v grad phi / |grad
phi|`` at a given ``k`` (:func:`collect_robot_demonstrations`): a per-step policy, so the student can represent
it exactly (the kernel's ``navfn`` re-evaluates the law at every substep, which no per-step policy can).
Cloning the teacher's own states leaves the student unsure exactly where it matters, close to the obstacles the
teacher keeps away from; DAgger rounds (the student drives, the teacher labels, the data aggregate) cover them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from navgame.envs.concat import ConcatVecEnv
from navgame.envs.vec import ObstacleVecEnv, RobotVecEnv
from navgame.policies import make_adversary
from navgame.policies.adversaries import command_over_cap
from navgame.sim import reset_hook
from navgame.sim.observations import navfn_features

__all__ = ["CloneResult", "collect_demonstrations", "collect_robot_demonstrations", "clone"]


@dataclass(frozen=True)
class CloneResult:
    """What the warm start did."""

    teacher: str
    samples: int
    epochs: int
    mse_before: float
    mse_after: float

    def to_dict(self) -> dict[str, Any]:
        """For the run's config.json."""
        return {
            "teacher": self.teacher,
            "samples": self.samples,
            "epochs": self.epochs,
            "mse_before": self.mse_before,
            "mse_after": self.mse_after,
        }


def collect_demonstrations(
    env: ObstacleVecEnv, teacher_spec: str, samples: int
) -> tuple[np.ndarray, np.ndarray]:
    """(observations, actions) of the teacher playing ``env`` (auto-resets included) until ``samples`` pairs."""
    teacher = make_adversary(teacher_spec)
    obs = np.asarray(env.reset(), dtype=np.float32)
    teacher.reset(env.sim)
    n = env.n
    xs, ys = [], []
    got = 0
    while got < samples:
        vel = np.asarray(teacher.act(env.sim), dtype=np.float64)
        act = command_over_cap(env.sim, vel).reshape(-1, n).astype(np.float32)
        xs.append(obs)
        ys.append(act)
        got += obs.shape[0]
        step_obs, _, dones, _ = env.step(act)
        obs = np.asarray(step_obs, dtype=np.float32)
        done_worlds = np.asarray(dones, dtype=bool).reshape(env.n_worlds, env.m).any(axis=1)
        if done_worlds.any():
            reset_hook(teacher, env.sim, np.asarray(done_worlds, dtype=np.bool_))
    return np.concatenate(xs)[:samples], np.concatenate(ys)[:samples]


def collect_robot_demonstrations(
    env: RobotVecEnv | ConcatVecEnv, k: float, samples: int, student: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """(observations, actions) until ``samples`` pairs: the navigation function's action at ``k`` (direction of
    ``-grad phi``, full speed) in the states of ``env`` (auto-resets included), driven by the teacher itself or,
    for DAgger (Ross et al. 2011), by ``student`` (an SB3 model, deterministic) while the teacher labels."""
    obs = np.asarray(env.reset(), dtype=np.float32)
    xs, ys = [], []
    got = 0
    while got < samples:
        act = np.concatenate([navfn_features(sim, k)[:, 1:] for sim in env.sims])
        xs.append(obs)
        ys.append(act)
        got += obs.shape[0]
        drive = act if student is None else student.predict(obs, deterministic=True)[0]
        step_obs, _, _, _ = env.step(drive)
        obs = np.asarray(step_obs, dtype=np.float32)
    return np.concatenate(xs)[:samples], np.concatenate(ys)[:samples]


def clone(
    model: Any,
    obs: np.ndarray,
    actions: np.ndarray,
    epochs: int,
    lr: float = 1e-3,
    batch: int = 4096,
    seed: int = 0,
    weights: np.ndarray | None = None,
) -> tuple[float, float]:
    """Fit the policy's mean action to ``actions`` (mean squared error, each pair weighted by ``weights`` if
    given, normalised to mean 1); returns the (unweighted) loss before and after."""

    policy = model.policy
    device = policy.device
    x = torch.as_tensor(obs, device=device)
    y = torch.as_tensor(actions, device=device)
    w = torch.ones(x.shape[0], device=device)
    if weights is not None:
        w = torch.as_tensor(np.asarray(weights, np.float32), device=device)
        w = w / w.mean()
    params = [
        p
        for name, p in policy.named_parameters()
        if not name.startswith(("value_net", "mlp_extractor.value"))
    ]
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)

    def mse() -> float:
        with torch.no_grad():
            return float(((policy.get_distribution(x).distribution.mean - y) ** 2).mean())

    before = mse()
    for _ in range(epochs):
        perm = torch.randperm(x.shape[0], generator=gen)
        for i in range(0, x.shape[0], batch):
            idx = perm[i : i + batch]
            err = ((policy.get_distribution(x[idx]).distribution.mean - y[idx]) ** 2).mean(dim=1)
            loss = (w[idx] * err).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return before, mse()
