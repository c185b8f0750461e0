"""The joint adversary's network: an SB3 actor-critic over a set of obstacle tokens.

:class:`ObstacleSetEncoder` embeds the global part of the joint observation (:mod:`navgame.policies.joint`)
as one token and every obstacle slot as another (each obstacle's numbers with the global embedding), then runs
``layers`` deep-set layers (:class:`DeepSetLayer`): every obstacle token is updated from itself, the masked
mean and max over all obstacle tokens and the global token, the global token from itself and the pools. The
layers treat the obstacle tokens as a set, so relabelling the obstacles permutes their outputs and nothing
else (``tests/test_joint.py`` checks it), and a world with fewer obstacles than slots is the same computation
on fewer tokens. Deep sets rather than attention for speed: torch's per-operation cost on tiny tensors
made a transformer encoder of the same width cost about as much per episode as the search it imitates
(docs/learned-red-team.md has the measurement); :class:`NumpyJoint` runs this network in numpy on the present
obstacles only.

:class:`JointPolicy` reads the actions off the obstacle tokens with one shared linear head (slot ``i``'s
velocity from token ``i``: equivariant) and the value off the global token after attention. The value thus
sees the whole world, every obstacle included: the centralised critic of MAPPO (Yu et al. 2022), which for a
joint policy over one team is the ordinary PPO critic. The Gaussian's state-independent log standard
deviations are one per action number (SB3's ``DiagGaussianDistribution``): exploration noise only, the
deterministic action (the mean) is exactly equivariant.

SB3 stores the policy class by reference and its keyword arguments in the model's zip, so a saved joint model
loads with ``PPO.load`` wherever navgame is installed.
"""

from __future__ import annotations

from typing import Any, cast

import numba
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from navgame.policies.joint import joint_layout

__all__ = ["DeepSetLayer", "JointPolicy", "NumpyJoint", "ObstacleSetEncoder", "fast_actions"]


def _pools(x: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
    """Masked mean and max over the present tokens: (N, k, w), (N, k) -> (N, 2w)."""
    p = present.unsqueeze(-1)
    mean = (x * p).sum(1) / p.sum(1).clamp_min(1.0)
    mx = torch.where(p > 0, x, torch.full_like(x, -1e9)).amax(1)
    return torch.cat([mean, mx], dim=-1)


class DeepSetLayer(nn.Module):
    """One equivariant layer (Zaheer et al. 2017, with a global token): each obstacle token is updated from
    itself, the masked mean and max of all tokens and the global token; the global token from itself and the
    pools. Residual, ReLU."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.own = nn.Linear(width, width)
        self.ctx = nn.Linear(3 * width, width, bias=False)
        self.g_own = nn.Linear(width, width)
        self.g_ctx = nn.Linear(2 * width, width, bias=False)

    def forward(
        self, g: torch.Tensor, x: torch.Tensor, present: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        pool = _pools(x, present)
        ctx = self.ctx(torch.cat([pool, g], dim=-1))
        x = x + torch.relu(self.own(x) + ctx.unsqueeze(1))
        g = g + torch.relu(self.g_own(g) + self.g_ctx(pool))
        return g, x


class ObstacleSetEncoder(BaseFeaturesExtractor):
    """Joint observation (N, d) -> tokens (N, (1 + slots) * width): the global token first, then the slots'."""

    def __init__(
        self,
        observation_space: spaces.Box,
        n: int = 2,
        slots: int = 8,
        width: int = 64,
        layers: int = 2,
    ) -> None:
        g, t = joint_layout(n)
        if observation_space.shape != (g + slots * t,):
            raise ValueError(
                f"joint observation of {n}-D worlds with {slots} slots has {g + slots * t} numbers, the space "
                f"has shape {observation_space.shape}"
            )
        super().__init__(observation_space, features_dim=(1 + slots) * width)
        self.g, self.t, self.slots, self.width = g, t, slots, width
        self.glob = nn.Linear(g, width)
        self.tok = nn.Linear(t, width)
        self.tok_g = nn.Linear(width, width, bias=False)
        self.blocks = nn.ModuleList(DeepSetLayer(width) for _ in range(layers))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        N = obs.shape[0]
        toks = obs[:, self.g :].reshape(N, self.slots, self.t)
        present = (toks[..., -1] > 0.5).to(obs.dtype)
        g = torch.relu(self.glob(obs[:, : self.g]))
        x = torch.relu(self.tok(toks) + self.tok_g(g).unsqueeze(1))
        for blk in self.blocks:
            g, x = blk(g, x, present)
        x = x * present.unsqueeze(-1)  # empty slots carry nothing
        return torch.cat([g, x.reshape(N, -1)], dim=1)


class _Split(nn.Module):
    """The tokens -> (policy latent: the slots' tokens, value latent: the global token)."""

    def __init__(self, width: int, slots: int) -> None:
        super().__init__()
        self.width = width
        self.latent_dim_pi = slots * width
        self.latent_dim_vf = width

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return features[:, self.width :]

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return features[:, : self.width]


class _TokenHead(nn.Module):
    """One linear map per slot token, shared: (N, slots * width) -> (N, slots * n)."""

    def __init__(self, width: int, n: int, slots: int) -> None:
        super().__init__()
        self.width, self.slots = width, slots
        self.lin = nn.Linear(width, n)

    def forward(self, latent: torch.Tensor) -> torch.Tensor:
        N = latent.shape[0]
        return self.lin(latent.reshape(N, self.slots, self.width)).reshape(N, -1)


class JointPolicy(ActorCriticPolicy):
    """SB3 actor-critic of the joint adversary (module docstring). ``n``, ``slots``, ``width``, ``layers``: the
    encoder's; every other argument is :class:`ActorCriticPolicy`'s."""

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Any,
        n: int = 2,
        slots: int = 8,
        width: int = 64,
        layers: int = 2,
        **kwargs: Any,
    ) -> None:
        if action_space.shape != (slots * n,):
            raise ValueError(
                f"the joint adversary's action is slots * n = {slots * n} numbers, the space has shape "
                f"{action_space.shape}"
            )
        self.joint = {"n": n, "slots": slots, "width": width, "layers": layers}
        kwargs["features_extractor_class"] = ObstacleSetEncoder
        kwargs["features_extractor_kwargs"] = dict(self.joint)
        kwargs["share_features_extractor"] = True
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        # SB3 reads latent_dim_pi / latent_dim_vf and calls forward / forward_actor / forward_critic: duck-typed
        self.mlp_extractor = _Split(self.joint["width"], self.joint["slots"])  # type: ignore[assignment]

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = _TokenHead(self.joint["width"], self.joint["n"], self.joint["slots"])
        nn.init.orthogonal_(self.action_net.lin.weight, gain=0.01)
        nn.init.zeros_(self.action_net.lin.bias)
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]  # as SB3's own _build does
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor"):
            data.pop(key, None)
        data.update(self.joint)
        return data


@numba.njit(cache=True)
def _mm(x: Any, w: Any) -> Any:  # pragma: no cover - compiled
    """``x @ w`` (float32 (r, k) @ (k, c)) summed in a fixed order, k ascending, in float64 per entry: the same
    bits on every machine and for every number of rows (BLAS picks its kernel, and so its summation order, by
    the CPU and the shape), so a joint adversary's episodes are reproducible across machines and batches."""
    r, k = x.shape
    c = w.shape[1]
    out = np.zeros((r, c), np.float64)
    for i in range(r):
        for q in range(k):
            xi = np.float64(x[i, q])
            for j in range(c):
                out[i, j] += xi * w[q, j]
    return out.astype(np.float32)


@numba.njit(cache=True)
def _token_sum(x: Any) -> Any:  # pragma: no cover - compiled
    """``x.sum(1)`` of float32 (N, m, w) tokens, summed in token order in float64 (see :func:`_mm`)."""
    N, m, wd = x.shape
    out = np.zeros((N, wd), np.float64)
    for i in range(N):
        for t in range(m):
            for j in range(wd):
                out[i, j] += x[i, t, j]
    return out.astype(np.float32)


class NumpyJoint:
    """The deterministic action of a :class:`JointPolicy` (the Gaussian's mean, clipped to [-1, 1]) in numpy,
    on the present obstacles only: the same function as ``model.predict(obs, deterministic=True)`` to float32
    rounding (``tests/test_joint.py``), a fraction of its cost (no torch call per layer; every world of a
    batch has the same obstacles, so the empty slots are left out of the products). Its products and sums run
    in a fixed order (:func:`_mm`), so its actions have the same bits on every machine and batch. Same call signature as
    :class:`navgame.policies.inference.MeanActions`: ``(obs (N, d), live (N,) or None) -> (N, slots * n)``;
    rows not live get 0. Weights are read once: a model that goes on training is not followed."""

    def __init__(self, model: Any) -> None:
        pol = model.policy
        if not isinstance(pol, JointPolicy):
            raise ValueError(f"NumpyJoint runs a JointPolicy, not a {type(pol).__name__}")
        ext = cast(ObstacleSetEncoder, pol.features_extractor)

        def w(lin: nn.Linear) -> tuple[Any, Any]:
            W = lin.weight.detach().cpu().numpy().astype(np.float32).T.copy()
            b = None if lin.bias is None else lin.bias.detach().cpu().numpy().astype(np.float32)
            return W, b

        self.g, self.t, self.slots, self.width = ext.g, ext.t, ext.slots, ext.width
        self.n = pol.joint["n"]
        self.glob, self.tok, self.tok_g = w(ext.glob), w(ext.tok), w(ext.tok_g)
        wd = self.width
        self.blocks = []
        for blk in cast(list[DeepSetLayer], list(ext.blocks)):  # context weights split by what they multiply
            ctx, gctx = w(blk.ctx)[0], w(blk.g_ctx)[0]
            self.blocks.append(
                (w(blk.own), ctx[:wd], ctx[wd : 2 * wd], ctx[2 * wd :], w(blk.g_own), gctx[:wd], gctx[wd:])
            )
        self.head = w(cast(_TokenHead, pol.action_net).lin)

    def __call__(self, obs: Any, live: Any = None) -> Any:
        obs = np.asarray(obs, np.float32)
        N = obs.shape[0]
        out = np.zeros((N, self.slots * self.n), np.float32)
        rows = np.arange(N) if live is None else np.flatnonzero(live)
        if rows.size == 0:
            return out
        o = obs[rows]
        toks = o[:, self.g :].reshape(rows.size, self.slots, self.t)
        present = toks[..., -1] > 0.5
        m = int(present.sum(1).max())
        if not present[:, :m].all():  # not the layout of one scenario: fall back to the masked computation
            m = self.slots
        toks, pres = toks[:, :m], present[:, :m, None].astype(np.float32)

        def lin(x: Any, wb: tuple[Any, Any]) -> Any:
            # one 2-D product over all tokens (a 3-D one would loop over the worlds in numpy)
            y = _mm(x.reshape(-1, x.shape[-1]), wb[0]).reshape(*x.shape[:-1], wb[0].shape[1])
            return y if wb[1] is None else y + wb[1]

        g = np.maximum(lin(o[:, : self.g], self.glob), 0.0)
        x = np.maximum(lin(toks, self.tok) + _mm(g, self.tok_g[0])[:, None], 0.0)
        full = bool(pres.all())  # one scenario's worlds: every kept slot present, no masks needed
        cnt = np.maximum(pres.sum(1), 1.0)
        for own, c_mean, c_max, c_g, g_own, gc_mean, gc_max in self.blocks:
            if full:
                mean, mx = _token_sum(x) / np.float32(x.shape[1]), x.max(1)
            else:
                mean = _token_sum(x * pres) / cnt
                mx = np.where(pres > 0, x, np.float32(-1e9)).max(1)
            c = _mm(mean, c_mean) + _mm(mx, c_max) + _mm(g, c_g)
            x = x + np.maximum(lin(x, own) + c[:, None], 0.0)
            g = g + np.maximum(lin(g, g_own) + _mm(mean, gc_mean) + _mm(mx, gc_max), 0.0)
        if not full:
            x = x * pres
        a = np.clip(lin(x, self.head), -1.0, 1.0).reshape(rows.size, m * self.n)
        out[rows, : m * self.n] = a
        return out


def fast_actions(model: Any, deterministic: bool = True) -> NumpyJoint | None:
    """:class:`NumpyJoint` for a deterministic :class:`JointPolicy` model, else None (play its ``predict``)."""
    if deterministic and isinstance(getattr(model, "policy", None), JointPolicy):
        return NumpyJoint(model)
    return None
