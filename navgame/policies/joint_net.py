"""The joint adversary's network: an SB3 actor-critic over a set of obstacle tokens.

:class:`ObstacleSetEncoder` embeds the global part of the joint observation (:mod:`navgame.policies.joint`)
as one token and every obstacle slot as another (each obstacle's numbers with the global embedding), then runs
``layers`` transformer encoder layers over them with the empty slots masked out as keys. No positional
encoding: the layers treat the obstacle tokens as a set, so relabelling the obstacles permutes their outputs
and nothing else (``tests/test_joint.py`` checks it), and a world with fewer obstacles than slots is the same
computation on fewer tokens.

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

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from navgame.policies.joint import joint_layout

__all__ = ["JointPolicy", "ObstacleSetEncoder"]


class ObstacleSetEncoder(BaseFeaturesExtractor):
    """Joint observation (N, d) -> tokens (N, (1 + slots) * width): the global token first, then the slots'."""

    def __init__(
        self,
        observation_space: spaces.Box,
        n: int = 2,
        slots: int = 8,
        width: int = 64,
        layers: int = 2,
        heads: int = 4,
    ) -> None:
        g, t = joint_layout(n)
        if observation_space.shape != (g + slots * t,):
            raise ValueError(
                f"joint observation of {n}-D worlds with {slots} slots has {g + slots * t} numbers, the space "
                f"has shape {observation_space.shape}"
            )
        super().__init__(observation_space, features_dim=(1 + slots) * width)
        self.g, self.t, self.slots, self.width = g, t, slots, width
        self.glob = nn.Sequential(nn.Linear(g, width), nn.ReLU(), nn.Linear(width, width))
        self.tok = nn.Sequential(nn.Linear(t + width, width), nn.ReLU(), nn.Linear(width, width))
        self.blocks = nn.ModuleList(
            nn.TransformerEncoderLayer(
                width, heads, dim_feedforward=2 * width, dropout=0.0, batch_first=True, norm_first=True
            )
            for _ in range(layers)
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        N = obs.shape[0]
        ge = self.glob(obs[:, : self.g])
        toks = obs[:, self.g :].reshape(N, self.slots, self.t)
        absent = toks[..., -1] < 0.5
        x = self.tok(torch.cat([toks, ge[:, None].expand(N, self.slots, self.width)], dim=-1))
        seq = torch.cat([ge[:, None], x], dim=1)
        mask = torch.cat([torch.zeros(N, 1, dtype=torch.bool, device=obs.device), absent], dim=1)
        for blk in self.blocks:
            seq = blk(seq, src_key_padding_mask=mask)
        return seq.reshape(N, -1)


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
    """SB3 actor-critic of the joint adversary (module docstring). ``n``, ``slots``, ``width``, ``layers``,
    ``heads``: the encoder's; every other argument is :class:`ActorCriticPolicy`'s."""

    def __init__(
        self,
        observation_space: spaces.Box,
        action_space: spaces.Box,
        lr_schedule: Any,
        n: int = 2,
        slots: int = 8,
        width: int = 64,
        layers: int = 2,
        heads: int = 4,
        **kwargs: Any,
    ) -> None:
        if action_space.shape != (slots * n,):
            raise ValueError(
                f"the joint adversary's action is slots * n = {slots * n} numbers, the space has shape "
                f"{action_space.shape}"
            )
        self.joint = {"n": n, "slots": slots, "width": width, "layers": layers, "heads": heads}
        kwargs["features_extractor_class"] = ObstacleSetEncoder
        kwargs["features_extractor_kwargs"] = dict(self.joint)
        kwargs["share_features_extractor"] = True
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _Split(self.joint["width"], self.joint["slots"])

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        self.action_net = _TokenHead(self.joint["width"], self.joint["n"], self.joint["slots"])
        nn.init.orthogonal_(self.action_net.lin.weight, gain=0.01)
        nn.init.zeros_(self.action_net.lin.bias)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor"):
            data.pop(key, None)
        data.update(self.joint)
        return data
