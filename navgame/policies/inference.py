"""Deterministic actions of an SB3 policy, straight through its network: the same numbers, bit for bit, as
``model.predict(obs, deterministic=True)``, without ``predict``'s per-call work.

``predict`` switches the policy to eval mode, converts and reshapes the observation, builds the action
distribution (a ``torch.distributions.Normal``, validating its arguments) and returns its mean, copied to numpy
and clipped to the action space. For a PPO ``ActorCriticPolicy`` with a diagonal Gaussian action distribution
and no squashing (every model ``navgame train-adversary`` and ``navgame train-robot`` ship) that mean is
``action_net(policy_net(features_extractor(obs)))``; :class:`MeanActions` runs exactly those modules' operations
(``F.linear`` is what ``nn.Linear`` calls, ``torch.tanh`` / ``torch.relu`` what ``nn.Tanh`` / ``nn.ReLU`` call,
the features extractor itself) on a float32 tensor sharing the observation's memory, and clips as ``predict``.

Finished worlds (``live``): only the live rows, padded to a multiple of a few rows with finished ones, go
through the network; the others get action 0 (the simulator discards a finished world's commands). A row's
numbers then pass through products with fewer rows than ``predict`` would use, and a matrix product's kernel
may depend on the number of rows (MKL takes another code path for 1-3 rows, with another summation order), so
each batch size is first checked on this machine (:meth:`MeanActions.compacts`): a fixed random batch of the
full size through the whole network, and a random subset of the smaller size and a random permutation of it,
must give every row the same bits; a different summation order would show in some of the thousands of numbers.
Where the check fails the whole batch is computed, as ``predict`` does. ``tests/test_inference.py`` compares the
actions with ``predict``'s.

A model this does not cover (another distribution, squashed actions, image or dict observations, layers other
than ``Linear``, ``Tanh`` and ``ReLU`` in its actor) is run through ``predict`` itself (:func:`mean_actions`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MeanActions", "PredictActions", "mean_actions"]

F32 = NDArray[np.float32]


def _supported(model: Any) -> bool:
    """Whether :class:`MeanActions` reproduces ``model.predict(obs, deterministic=True)`` for this model."""
    try:
        from gymnasium import spaces
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy
        from torch import nn
    except ImportError:  # pragma: no cover - SB3 is what loaded the model
        return False
    pol = getattr(model, "policy", None)
    if not isinstance(pol, ActorCriticPolicy) or type(pol.action_dist) is not DiagGaussianDistribution:
        return False
    obs_space, act_space = pol.observation_space, pol.action_space
    if not isinstance(obs_space, spaces.Box) or len(obs_space.shape) != 1 or pol.squash_output:
        return False  # a 1-D Box is never an image: preprocess_obs only casts it to float32
    if not isinstance(act_space, spaces.Box) or not isinstance(pol.action_net, nn.Linear):
        return False
    net = pol.mlp_extractor.policy_net
    return isinstance(net, nn.Sequential) and all(isinstance(m, nn.Linear | nn.Tanh | nn.ReLU) for m in net)


class MeanActions:
    """``model.predict(obs, deterministic=True)[0]`` of a supported SB3 model (module docstring), fast.

    Call it with float32 observations (N, d) and optionally ``live`` (N,) bool: rows that are not live get
    action 0 (and are skipped where that is checked to change no live row's bits). Returns float32 actions
    (N, *action_shape) clipped to the action space. The model's weights are used in place (a model that goes
    on training is seen as it is).
    """

    def __init__(self, model: Any) -> None:
        from stable_baselines3.common.torch_layers import FlattenExtractor
        from torch import nn

        if not _supported(model):
            raise ValueError(
                f"{type(model).__name__}: not a policy MeanActions reproduces; use PredictActions"
            )
        pol = model.policy
        pol.set_training_mode(False)  # what predict does first (no dropout or batch norm in these layers)
        ext = pol.pi_features_extractor
        # FlattenExtractor of (N, d) is the tensor itself (nn.Flatten(start_dim=1) returns a view)
        self._extractor = None if type(ext) is FlattenExtractor else ext
        self._layers: list[tuple[Any, Any] | str] = []
        for layer in pol.mlp_extractor.policy_net:
            if isinstance(layer, nn.Linear):
                self._layers.append((layer.weight.detach(), layer.bias.detach()))  # same storage, no autograd
            else:
                self._layers.append("tanh" if isinstance(layer, nn.Tanh) else "relu")
        self._head = (pol.action_net.weight.detach(), pol.action_net.bias.detach())
        self._grad_free = not any(p.requires_grad for p in ext.parameters())
        self.obs_dim = int(pol.observation_space.shape[0])
        self.action_shape = tuple(pol.action_space.shape)
        self._width = int(np.prod(self.action_shape))
        self._low = np.asarray(pol.action_space.low, np.float32).reshape(-1)
        self._high = np.asarray(pol.action_space.high, np.float32).reshape(-1)
        self._compacts: dict[tuple[int, int, int], bool] = {}
        self._probes: dict[int, tuple[F32, F32, Any]] = {}

    def __call__(self, obs: NDArray[Any], live: NDArray[np.bool_] | None = None) -> F32:
        x = np.ascontiguousarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        rows = x.shape[0]
        if live is None or live.all():
            mean = self.forward(x)
        else:
            live = np.asarray(live, bool)
            pick = self._padded(live)
            if self.compacts(rows, pick.size):
                mean = np.zeros((rows, self._width), np.float32)
                mean[pick] = self.forward(x[pick])
            else:
                mean = self.forward(x)
            mean[~live] = 0.0
        act = np.clip(mean, self._low, self._high)
        return act.reshape((rows, *self.action_shape))

    def forward(self, x: F32) -> F32:
        """The mean action (before clipping) of float32 observations (N, d), C-contiguous."""
        torch = _torch()
        if self._grad_free:
            return self._chain(torch.from_numpy(x))
        with torch.inference_mode():
            return self._chain(torch.from_numpy(x))

    def _chain(self, t: Any) -> F32:
        linear = _torch().nn.functional.linear
        fresh = False  # whether t is this call's own tensor (not the observations' memory)
        if self._extractor is not None:
            t = self._extractor(t)
        for layer in self._layers:
            if isinstance(layer, tuple):
                t, fresh = linear(t, *layer), True
                continue
            if not fresh:
                t, fresh = t.clone(), True
            t = t.tanh_() if layer == "tanh" else t.relu_()
        out: F32 = linear(t, *self._head).numpy()
        return out

    def _padded(self, live: NDArray[np.bool_]) -> NDArray[np.intp]:
        """The live rows and the first finished ones, as many as make the count a multiple of a step that
        grows with the batch (a handful of distinct sizes to check per batch)."""
        rows = live.shape[0]
        step = max(4, rows // 32)
        n_live = int(np.count_nonzero(live))
        extra = min(rows, -(-n_live // step) * step) - n_live
        if extra:
            dead = ~live
            live = live | (dead & (np.cumsum(dead) <= extra))
        return np.flatnonzero(live)

    def compacts(self, rows: int, subset: int) -> bool:
        """Whether ``subset`` rows taken out of a batch of ``rows`` get the bits they get in the whole batch
        (checked once per size and torch thread count: the module docstring)."""
        key = (rows, subset, _torch().get_num_threads())
        ok = self._compacts.get(key)
        if ok is None:
            ok = self._check(rows, subset)
            self._compacts[key] = ok
        return ok

    def _check(self, rows: int, subset: int) -> bool:
        if subset < 1:
            return False
        probe = self._probes.get(rows)
        if probe is None:
            rng = np.random.default_rng(rows)
            scale = rng.choice(np.array([0.1, 1.0, 4.0], np.float32), size=(rows, 1))
            x = (rng.standard_normal((rows, self.obs_dim), np.float32) * scale).astype(np.float32)
            full = self.forward(x)
            perm = rng.permutation(rows)
            if not np.array_equal(self.forward(np.ascontiguousarray(x[perm])), full[perm]):
                full = np.full_like(full, np.nan)  # a row's bits depend on its place: never compact
            probe = (x, full, rng)
            self._probes[rows] = probe
        x, full, rng = probe
        pick = np.sort(rng.choice(rows, size=subset, replace=False))
        return bool(np.array_equal(self.forward(np.ascontiguousarray(x[pick])), full[pick]))


class PredictActions:
    """The fallback: ``model.predict(obs, deterministic)[0]`` with the same call signature as
    :class:`MeanActions` (``live`` is ignored: every row is computed)."""

    def __init__(self, model: Any, deterministic: bool = True) -> None:
        self.model = model
        self.deterministic = deterministic

    def __call__(self, obs: NDArray[Any], live: NDArray[np.bool_] | None = None) -> NDArray[Any]:
        act, _ = self.model.predict(obs, deterministic=self.deterministic)
        return np.asarray(act)


def mean_actions(model: Any, deterministic: bool = True) -> MeanActions | PredictActions:
    """The fast path for ``model`` (:class:`MeanActions`) where it covers it and ``deterministic``, else
    :class:`PredictActions`."""
    if deterministic and _supported(model):
        return MeanActions(model)
    return PredictActions(model, deterministic)


def _torch() -> Any:
    """torch, imported when a model is first run (``navgame list`` and the scripted benchmark never load it);
    not kept on the instances, so a controller or adversary that holds one can be deep-copied (the portfolio's
    and the union's forecasts copy the robot)."""
    import torch  # local on purpose: see the docstring

    return torch
