"""PPO from a config, and the learn loop with checkpoints that both trainers run.

:func:`open_model` builds a fresh SB3 ``PPO`` from a :class:`~training.config.PPOConfig`, or loads the
run's latest checkpoint to resume it; :func:`learn` trains it to ``cfg.timesteps`` with checkpoints at
rollout boundaries, the training episodes' outcome rates and a progress bar, then saves the final checkpoint
and ``model.zip``.

Budgets: PPO's ``learn(N)`` collects whole rollouts of ``n_steps * num_envs`` timesteps and stops at the
first rollout boundary at or past ``N``, so a run does ``ceil(N / rollout) * rollout`` timesteps
(:func:`training.runs.planned_timesteps`). A resumed run continues from the latest checkpoint (model,
optimizer state, timestep count) up to the same total; its environments start fresh episodes, with episode
seeds past those already used.

Interruptions: Ctrl-C (``KeyboardInterrupt``) or SIGTERM during :func:`learn` saves a checkpoint at the
interruption (model, optimizer state, VecNormalize statistics) at the last rollout boundary whose data the
model has learned from (during a rollout: the one it started at; during the update: the one it ended at), so
every checkpoint sits on a rollout boundary and ``--resume`` reaches the same total; then
:class:`TrainingInterrupted` (a ``KeyboardInterrupt``) says what was kept.

This module imports Stable-Baselines3 and torch (slow): the trainers import it when they train.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.type_aliases import RolloutBufferSamples
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from navgame.cli import sigterm_interrupts
from navgame.envs.concat import ConcatVecEnv
from navgame.envs.vec import ObstacleVecEnv, RobotVecEnv
from training.callbacks import OutcomeLogger, RolloutCheckpoint, TqdmProgress
from training.config import PPOConfig
from training.runs import RunFile, checkpoint_path, latest_checkpoint, planned_timesteps, vecnormalize_path

__all__ = [
    "NavPPO",
    "SharedTrunk",
    "features_extractor",
    "trunk_arch",
    "policy_kwargs",
    "ppo_settings",
    "normalize",
    "open_model",
    "learn",
    "TrainingInterrupted",
    "unchecked_distributions",
]


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C or SIGTERM after :func:`learn` saved ``checkpoint`` at ``timesteps`` of
    ``planned``; ``str()`` says what was kept."""

    def __init__(self, checkpoint: Path, timesteps: int, planned: int, normalized: bool) -> None:
        kept = "model, optimizer state" + (", VecNormalize statistics" if normalized else "")
        super().__init__(f"interrupted at {timesteps} of {planned} timesteps; kept {checkpoint} ({kept})")
        self.checkpoint = checkpoint
        self.timesteps = timesteps
        self.planned = planned


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM wait while the block (saving a checkpoint) runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in held.items():
            signal.signal(sig, old)


class SharedTrunk(BaseFeaturesExtractor):
    """One MLP (``net_arch``, ``activation``) whose last hidden layer both the policy's and the value's linear
    heads read: SB3's features extractor, shared (``share_features_extractor``), with empty ``net_arch``
    heads. ``inner_class`` (with ``inner_kwargs``): a features extractor of the trainer's own (the robot's
    :class:`~baselines.geometry.GeometryFeatures`) that the MLP reads instead of the observation. SB3 stores
    the classes by reference, so such a model loads wherever navgame is installed."""

    def __init__(
        self,
        observation_space: spaces.Box,
        net_arch: Sequence[int],
        activation: str = "relu",
        inner_class: type[BaseFeaturesExtractor] | None = None,
        inner_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(observation_space, features_dim=int(net_arch[-1]))
        act = torch.nn.Tanh if activation == "tanh" else torch.nn.ReLU
        layers: list[torch.nn.Module] = [torch.nn.Flatten()]
        width = int(np.prod(observation_space.shape))
        self._has_inner = inner_class is not None
        if inner_class is not None:
            inner = inner_class(observation_space, **(inner_kwargs or {}))
            layers, width = [inner], int(inner.features_dim)
        for h in net_arch:
            layers += [torch.nn.Linear(width, int(h)), act()]
            width = int(h)
        self.mlp = torch.nn.Sequential(*layers)

    @property
    def inner(self) -> BaseFeaturesExtractor | None:
        """The trainer's features extractor the MLP reads (``inner_class``), or None."""
        return cast(BaseFeaturesExtractor, self.mlp[0]) if self._has_inner else None

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.mlp(observations)


def features_extractor(policy: Any) -> Any:
    """The features extractor an SB3 policy reads its observations with: inside a :class:`SharedTrunk`, the
    trunk's ``inner`` (None: the observation itself); else the policy's own (SB3's ``FlattenExtractor``
    where the trainer adds none)."""
    ext = policy.features_extractor
    return ext.inner if isinstance(ext, SharedTrunk) else ext


def trunk_arch(policy: Any) -> list[int]:
    """The hidden layer sizes of an SB3 policy built by :func:`policy_kwargs` (the config's ``net_arch``):
    its :class:`SharedTrunk`'s, or its policy network's."""
    ext = policy.features_extractor
    if isinstance(ext, SharedTrunk):
        return [m.out_features for m in ext.mlp if isinstance(m, torch.nn.Linear)]
    arch = policy.net_arch
    return list(arch["pi"] if isinstance(arch, dict) else arch)


def policy_kwargs(cfg: PPOConfig) -> dict[str, Any]:
    """The MLP of ``cfg``: layer sizes, activation, initial log standard deviation, and the trainer's own
    additions (:meth:`~training.config.PPOConfig.extra_policy_kwargs`, e.g. a features extractor). With
    ``shared_trunk`` the MLP is a :class:`SharedTrunk` and the heads are linear."""
    extra = cfg.extra_policy_kwargs()
    if cfg.shared_trunk:
        trunk: dict[str, Any] = {"net_arch": list(cfg.net_arch), "activation": cfg.activation}
        if "features_extractor_class" in extra:  # the trunk reads the trainer's own extractor
            trunk["inner_class"] = extra.pop("features_extractor_class")
            trunk["inner_kwargs"] = dict(extra.pop("features_extractor_kwargs", {}))
        extra = {
            "features_extractor_class": SharedTrunk,
            "features_extractor_kwargs": trunk,
            "share_features_extractor": True,
            **extra,
        }
    return {
        "net_arch": [] if cfg.shared_trunk else list(cfg.net_arch),
        "activation_fn": torch.nn.Tanh if cfg.activation == "tanh" else torch.nn.ReLU,
        "log_std_init": cfg.initial_log_std(),
        # fused Adam: one kernel per step instead of a loop over the parameters (the same algorithm)
        "optimizer_kwargs": {"fused": True},
        **extra,
    }


def normalize(env: VecEnv, ckpt: Path | None, gamma: float) -> VecNormalize:
    """``env`` in VecNormalize (observations and rewards): fresh statistics, or those saved with ``ckpt``."""
    if ckpt is None:
        return VecNormalize(env, gamma=gamma)
    path = vecnormalize_path(ckpt)
    if not path.exists():
        raise FileNotFoundError(f"--resume: VecNormalize statistics {str(path)!r} are missing")
    return VecNormalize.load(str(path), env)


class TensorRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer whose minibatches are rows of tensors made once per rollout.

    SB3's :class:`~stable_baselines3.common.buffers.RolloutBuffer` copies every minibatch out of its numpy
    arrays into new tensors (``_get_samples``: fancy indexing, then ``torch.tensor``). This one wraps the
    flattened arrays as tensors once (no copy) and gathers rows with ``index_select``; the permutation, the
    values and so the training are SB3's, bit for bit.
    """

    _FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")

    def reset(self) -> None:
        super().reset()
        self._tensors: tuple[torch.Tensor, ...] | None = None

    def _get_samples(self, batch_inds: Any, env: Any = None) -> RolloutBufferSamples:
        if self._tensors is None:  # after get() flattened the arrays (generator_ready)
            arrays = [getattr(self, name) for name in self._FIELDS]
            self._tensors = tuple(
                torch.as_tensor(a if i < 2 else a.reshape(-1), device=self.device)
                for i, a in enumerate(arrays)
            )
        idx = torch.as_tensor(batch_inds, device=self.device)
        return RolloutBufferSamples(*(torch.index_select(t, 0, idx) for t in self._tensors))


class NavPPO(PPO):
    """SB3's PPO, reading a step's episode statistics from the slots that finished it only.

    SB3 looks up ``"episode"`` and ``"is_success"`` in every slot's info at every step (256 dictionaries a
    step at the adversary trainer's defaults, a tenth of its rollout time); Monitor and VecMonitor put them in
    finished slots' infos only, so this reads the same values. The training is SB3's, bit for bit, and a saved
    model is SB3's PPO file (``PPO.load`` loads it). An update that leaves a weight NaN or infinite raises a
    one-line ``ValueError`` (with the distributions unchecked, nothing else would stop it before a
    checkpoint).
    """

    def train(self) -> None:
        """SB3's update, then a check that it left every weight finite: a diverged update stops the run
        before a checkpoint could keep it (the checkpoints before it are intact)."""
        super().train()
        if not all(bool(torch.isfinite(w).all()) for w in self.policy.parameters()):
            raise ValueError(
                f"PPO diverged: the update after {self.num_timesteps} timesteps left non-finite weights; "
                "--resume from the last checkpoint with a lower learning_rate or max_grad_norm"
            )

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: np.ndarray | None = None) -> None:
        if dones is not None:
            done = np.flatnonzero(dones)
            infos, dones = [infos[i] for i in done], np.asarray(dones)[done]
        super()._update_info_buffer(infos, dones)


@contextlib.contextmanager
def unchecked_distributions() -> Iterator[None]:
    """torch.distributions without argument validation (restored on exit): SB3 builds a ``Normal`` at every
    rollout step and every minibatch, and validating its arguments and samples costs time without changing a
    number; :meth:`NavPPO.train` checks the weights after every update instead."""
    before = torch.distributions.Distribution._validate_args  # no public getter
    torch.distributions.Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        torch.distributions.Distribution.set_default_validate_args(before)


def tensor_buffer(model: PPO) -> PPO:
    """``model`` with a :class:`TensorRolloutBuffer` in place of SB3's (the same size and settings; the class
    is not saved with the model, so its files load anywhere SB3 does)."""
    b = model.rollout_buffer
    if type(b) is RolloutBuffer:
        model.rollout_buffer = TensorRolloutBuffer(
            b.buffer_size,
            b.observation_space,
            b.action_space,
            device=b.device,
            gamma=b.gamma,
            gae_lambda=b.gae_lambda,
            n_envs=b.n_envs,
        )
    return model


def ppo_settings(cfg: PPOConfig, num_envs: int) -> dict[str, Any]:
    """SB3 PPO's hyperparameters from ``cfg`` for an env of ``num_envs`` slots (the minibatch at most one
    rollout): a fresh model's arguments, or the ``custom_objects`` of a loaded one."""
    return {
        "n_steps": cfg.n_steps,
        "batch_size": min(cfg.batch_size, cfg.n_steps * num_envs),
        "n_epochs": cfg.n_epochs,
        "learning_rate": cfg.learning_rate,
        "gamma": cfg.gamma,
        "gae_lambda": cfg.gae_lambda,
        "clip_range": cfg.clip_range,
        "ent_coef": cfg.ent_coef,
        "vf_coef": cfg.vf_coef,
        "max_grad_norm": cfg.max_grad_norm,
    }


def open_model(
    cfg: PPOConfig, env: VecEnv, out: Path, ckpt: Path | None, seed_env: bool = True, verbose: int = 0
) -> PPO:
    """A fresh PPO for ``cfg`` on ``env`` (``ckpt is None``), or the checkpoint ``ckpt`` to resume.

    ``seed_env``: seed ``env`` with ``cfg.seed`` (navgame's VecEnvs; on resume their episode seeds continue
    past those used, :meth:`~navgame.envs.vec.RobotVecEnv.skip_episodes`). ``False`` for an env seeded
    when it was built (SuperSuit's ConcatVecEnv has no ``seed()``).
    """
    torch.set_num_threads(1)  # small MLPs: one thread is fastest (and the machine is shared)
    tb = str(out / "tb")
    if ckpt is None:
        set_random_seed(cfg.seed)
        if seed_env:
            env.seed(cfg.seed)
        return tensor_buffer(
            NavPPO(
                "MlpPolicy",
                env,
                **ppo_settings(cfg, env.num_envs),
                policy_kwargs=policy_kwargs(cfg),
                tensorboard_log=tb,
                device="cpu",
                verbose=verbose,
            )
        )
    try:
        model = NavPPO.load(str(ckpt), env=env, device="cpu", tensorboard_log=tb)
    except ValueError as exc:
        if "spaces do not match" not in str(exc):
            raise
        raise ValueError(
            f"checkpoint {ckpt} does not fit the environment of this config ({exc}); the scenario (its number "
            "of obstacles) cannot change in a resumed run: start a new run with another --out"
        ) from None
    if model.n_steps != cfg.n_steps or model.n_envs != env.num_envs:
        raise ValueError(
            f"checkpoint {ckpt.name} was trained with n_steps={model.n_steps}, {model.n_envs} envs; the "
            f"config asks for n_steps={cfg.n_steps}, {env.num_envs} envs: resume with the run's own config"
        )
    set_random_seed(cfg.seed + model.num_timesteps)  # fresh, reproducible randomness after the resume point
    if seed_env:
        env.seed(cfg.seed)
        base = env.unwrapped
        if not isinstance(base, ObstacleVecEnv | RobotVecEnv | ConcatVecEnv):
            raise TypeError(f"seed_env needs one of navgame's VecEnvs, not a {type(base).__name__}")
        base.skip_episodes(model.num_timesteps + cfg.n_worlds)  # episode seeds not yet used
    return tensor_buffer(model)


def learn(
    model: PPO,
    cfg: PPOConfig,
    out: Path,
    callbacks: Sequence[BaseCallback] = (),
    progress: bool = False,
    tb_log_name: str = "ppo",
) -> float:
    """Train ``model`` up to ``cfg.timesteps`` (continuing its count), then save the final checkpoint and
    ``out/model.zip``; returns the training wall time in seconds.

    Checkpoints every ``cfg.checkpoint_every`` timesteps at rollout boundaries (with the VecNormalize
    statistics, if any), ``rollout/capture_rate`` and ``rollout/collision_rate`` in TensorBoard, ``callbacks``
    as well, and with ``progress`` a progress bar on stderr over the planned timesteps. On Ctrl-C or SIGTERM
    a checkpoint is saved and :class:`TrainingInterrupted` raised (see the module docstring).
    """
    env = model.get_env()
    assert env is not None
    normalized = model.get_vec_normalize_env() is not None
    ckpt_cb = RolloutCheckpoint(cfg.checkpoint_every, out / "checkpoints", save_vecnormalize=normalized)
    planned = planned_timesteps(cfg, env.num_envs)
    cbs: list[BaseCallback] = [ckpt_cb, *callbacks, OutcomeLogger()]
    bar = TqdmProgress(planned)
    if progress:
        cbs.append(bar)
    start = int(model.num_timesteps)
    t0 = time.perf_counter()
    try:
        with sigterm_interrupts(), unchecked_distributions():
            if cfg.timesteps > start:
                model.learn(
                    total_timesteps=cfg.timesteps - start,
                    callback=cbs,
                    reset_num_timesteps=start == 0,
                    tb_log_name=tb_log_name,
                )
            else:
                print(f"the run in {out} already has {start} >= {cfg.timesteps} timesteps; saving its model")
    except KeyboardInterrupt:
        with _signals_held():
            bar.close()
            ckpt_cb.model = model
            model.num_timesteps = ckpt_cb.boundary(start)
            path = ckpt_cb.save_now()
            run_file = RunFile(out, cfg)
            if run_file.history:
                run_file.history[-1].update(
                    interrupted_at=int(model.num_timesteps), train_wall_s=round(time.perf_counter() - t0, 1)
                )
                run_file.write()
        raise TrainingInterrupted(path, model.num_timesteps, planned, normalized) from None
    wall = time.perf_counter() - t0
    ckpt_cb.model = model
    if latest_checkpoint(out) != checkpoint_path(out, model.num_timesteps):
        ckpt_cb.save_now()
    model.save(str(out / "model.zip"))
    return wall
