"""The settings of an adversary training run (:class:`TrainConfig`: its fields are the flags of ``navgame
train-adversary`` and the keys of its TOML files)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from navgame.policies.learned import build_base, check_gate_base
from training.config import ConfigError, PPOConfig

__all__ = ["TrainConfig", "RESIDUAL_LOG_STD_INIT"]


@dataclass
class TrainConfig(PPOConfig):
    """Everything that defines a PPO adversary run (the fields of :class:`~training.config.PPOConfig` and
    these). Lengths are in timesteps = agent-steps (one obstacle of one world for one step)."""

    FORMER_DEFAULTS = {"shared_trunk": False}  # runs saved before the shared trunk became the default

    path: str = "native"
    """``native`` (:class:`navgame.envs.vec.ObstacleVecEnv`) or ``supersuit`` (PettingZoo env through SuperSuit)."""
    robot: str | None = None
    """The robot to beat: a controller spec (``navfn:k=10``, ``orca``, ``ppo:PATH``, any registered name);
    ``None``: the scenario's own."""
    ratio_range: list[float] | None = None
    """``[lo, hi]``: every episode draws its speed ratio log-uniformly from this range (each world its own,
    through the simulator's per-world caps; the ratio is in the observation), so one policy covers the range.
    Evaluations stay at ``speed_ratio``."""
    imitate: str | None = None
    """Warm start: behaviour-clone this scripted adversary (e.g. ``intercept``) into the policy before PPO
    (:mod:`training.imitation`); fresh runs only."""
    base: str | None = None
    """Residual learning: the scripted adversary (a spec such as ``switch``, ``cage``, ``widecup``) whose
    velocities the policy corrects (see the module docstring); the policy starts as exactly this strategy.
    ``None``: the action is the velocity. Excludes ``imitate``."""
    residual_scale: float = 0.5
    """With ``base``: the largest correction per axis as a fraction of the obstacle speed cap (> 0; 0.5: half
    the cap, 2: enough to override the base completely)."""
    residual_gate: bool = False
    """With a portfolio ``base``: the correction acts only in the worlds where the portfolio's forecast finds no
    member that blocks the robot (a gated residual, :mod:`navgame.policies.learned`); elsewhere the portfolio
    plays alone, exactly as forecast."""
    block_reward: float | None = None
    """With ``residual_gate``: a training world ends when the portfolio finds a block (certain from there: it
    then plays alone, as forecast), the obstacles paid this much if the correction was acting until then (see
    :class:`navgame.envs.vec.ObstacleVecEnv`); ``None``: worlds run to their end. Evaluations play whole
    episodes either way."""
    imitate_samples: int = 200_000
    """Demonstration (observation, action) pairs for the warm start."""
    imitate_epochs: int = 10
    """Passes over the demonstrations."""
    shared_trunk: bool = True
    """The policy and the value share their hidden layers (one MLP, two linear heads): half the update's
    arithmetic of separate networks, and as fast to learn (``docs/performance.md`` has the timings and the
    curves). ``false``: one MLP each (SB3's layout, and every shipped model's)."""
    n_worlds: int = 64
    """Worlds simulated at once (native path) or env copies (SuperSuit path); 64 worlds of 4 obstacles fill a
    rollout of 32,768 agent-steps at ``n_steps = 128``."""
    batch_size: int = 4096
    """Minibatch size (at most one rollout): 8 minibatches per epoch of the default rollout. With ``n_worlds``
    and the ReLU network, the defaults train twice as fast as 16 worlds, minibatches of 1,024 and tanh, and
    learn at least as well (``docs/performance.md``)."""
    n_epochs: int = 4
    """Passes over each rollout. Four rather than PPO's usual five: a fifth less update for the same learning
    per second (``docs/performance.md`` has the curves: the 0.05 capture rate a few steps later, as soon in
    seconds, and as low at the end). Runs saved with five resume with five (their ``config.json``)."""
    reward_shaping: float = 1.0
    """Weight of the potential-based term ``phi_t - phi_{t-1}`` (0: off); see :mod:`navgame.envs.vec`."""
    collision_reward: float = 1.0
    """The obstacles' reward when the robot collides (capture is -1, timeout 0)."""
    distance_shaping: float = 0.0
    """Weight of the potential-based term ``(d_t - d_{t-1}) / rho0``, ``d`` the robot's distance to the target
    (native path; 0: off); see :class:`navgame.envs.vec.ObstacleVecEnv`."""
    normalize: bool = False
    """VecNormalize of observations and rewards (its statistics are checkpointed beside the model). Off by
    default: observations are already scaled by rho0, and a model without it loads as ``ppo:PATH`` as is."""
    eval_every: int = 100_000
    """Evaluate the deterministic policy as an adversary every this many timesteps (0: only at the end)."""
    eval_episodes: int = 100
    """Episodes of each evaluation."""
    eval_seed: int = 1_000_000
    """Evaluation episodes use seeds ``eval_seed, eval_seed + 1, ...`` (disjoint from training seeds)."""

    def checks(self) -> dict[str, bool]:
        """:meth:`PPOConfig.checks` and this config's own fields."""
        return {
            **super().checks(),
            "path": self.path in ("native", "supersuit"),
            "ratio_range": self.ratio_range is None
            or (len(self.ratio_range) == 2 and 0 < self.ratio_range[0] <= self.ratio_range[1]),
            "residual_scale": self.residual_scale > 0 and math.isfinite(self.residual_scale),
            "block_reward": self.block_reward is None or math.isfinite(self.block_reward),
            "imitate_samples": self.imitate_samples >= 1,
            "imitate_epochs": self.imitate_epochs >= 0,
            "eval_every": self.eval_every >= 0,
            "eval_episodes": self.eval_episodes >= 1,
        }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.block_reward is not None and not self.residual_gate:
            raise ConfigError(
                "block_reward needs residual_gate = true (and a portfolio base); drop block_reward"
            )
        if self.base is None:
            if self.residual_gate:
                raise ConfigError('residual_gate needs a base (a portfolio, e.g. base = "portfolio")')
            return
        if self.imitate is not None:
            raise ConfigError(
                f"base={self.base!r} and imitate={self.imitate!r} exclude each other: a residual adversary "
                "starts as its base already (drop imitate)"
            )

        try:
            base = build_base(self.base)
        except ValueError as exc:
            raise ConfigError(f"base={self.base!r} is not an adversary spec: {exc}") from None
        if self.residual_gate:
            try:
                check_gate_base(base)
            except ValueError as exc:
                raise ConfigError(f"residual_gate: {exc}") from None

    def initial_log_std(self) -> float:
        """``log_std_init``; unset: :data:`RESIDUAL_LOG_STD_INIT` with ``base``, else 0.0."""
        if self.log_std_init is None and self.base is not None:
            return RESIDUAL_LOG_STD_INIT
        return super().initial_log_std()


RESIDUAL_LOG_STD_INIT = -1.5
"""A residual policy's default initial log standard deviation: exploration of about 0.22 of
``residual_scale`` around its base."""
