"""Observation encoder and decoder for any mix of state vectors and camera images, and the goal
(query) encoder g^theta: a learnable goal vector plus optional goal-vector and goal-image parts.

Observations are dicts of tensors with a flat leading batch [N, ...]: "state" [N, D],
"goal" [N, G], "image/<cam>" [N, H, W, 3] uint8 (the episode columns' keys).
"""

from __future__ import annotations

import torch
from torch import nn

from myoe_agent.core.conf.config import EncoderConfig, HeadsConfig, QueryConfig
from myoe_agent.core.model.distributions import symlog
from myoe_agent.core.model.networks import MLP, ConvDecoder, ConvEncoder
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


def vector_keys(spec: RobotSpec, include_goal: bool) -> tuple[str, ...]:
    keys = ("state",) if spec.state_dim else ()
    return keys + (("goal",) if spec.goal_dim and include_goal else ())


def observation_image_keys(spec: RobotSpec, goal_image_keys: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(k for k in spec.image_keys if k not in goal_image_keys)


def _vector_sizes(spec: RobotSpec, keys: tuple[str, ...]) -> list[int]:
    return [spec.observation_shapes()[k][0] for k in keys]


def _concat_images(obs: dict[str, Tensor], keys: tuple[str, ...]) -> Tensor:
    return torch.cat([obs[k] for k in keys], -1) if len(keys) > 1 else obs[keys[0]]


class ObservationEncoder(nn.Module):
    """e_t = concat(MLP(symlog(vectors)), CNN(images)); the embedding of o_t."""

    def __init__(self, spec: RobotSpec, cfg: EncoderConfig, goal_image_keys=(),
                 channels_last: bool = True) -> None:
        super().__init__()
        self.symlog = cfg.symlog
        self.vec_keys = vector_keys(spec, cfg.include_goal)
        self.img_keys = observation_image_keys(spec, tuple(goal_image_keys))
        if not self.vec_keys and not self.img_keys:
            raise ValueError("the observation encoder has no inputs (no state, goal or camera)")
        self.out_size = 0
        if self.vec_keys:
            self.mlp = MLP(sum(_vector_sizes(spec, self.vec_keys)), cfg.mlp_units,
                           cfg.mlp_layers, norm=cfg.norm, act=cfg.act)
            self.out_size += self.mlp.out_size
        if self.img_keys:
            self.cnn = ConvEncoder(3 * len(self.img_keys), spec.image_height, spec.image_width,
                                   cfg.cnn_depth, cfg.cnn_mults, cfg.cnn_kernel, cfg.norm,
                                   cfg.act, channels_last)
            self.out_size += self.cnn.out_size

    def forward(self, obs: dict[str, Tensor]) -> Tensor:
        parts = []
        if self.vec_keys:
            x = torch.cat([obs[k].float() for k in self.vec_keys], -1)
            parts.append(self.mlp(symlog(x) if self.symlog else x))
        if self.img_keys:
            parts.append(self.cnn(_concat_images(obs, self.img_keys)))
        return torch.cat(parts, -1) if len(parts) > 1 else parts[0]


class ObservationDecoder(nn.Module):
    """p(o_t | s^o_t, h_t) (paper eq. 4b): symlog-MSE for vectors, MSE for images."""

    def __init__(self, spec: RobotSpec, inp: int, enc: EncoderConfig, heads: HeadsConfig,
                 goal_image_keys=(), channels_last: bool = True) -> None:
        super().__init__()
        self.symlog = enc.symlog
        self.vec_keys = vector_keys(spec, enc.include_goal)
        self.vec_sizes = _vector_sizes(spec, self.vec_keys)
        self.img_keys = observation_image_keys(spec, tuple(goal_image_keys)) \
            if heads.decode_images else ()
        if self.vec_keys:
            self.mlp = MLP(inp, heads.decoder_units, heads.decoder_layers, sum(self.vec_sizes),
                           norm=heads.norm, act=heads.act)
        if self.img_keys:
            self.cnn = ConvDecoder(inp, 3 * len(self.img_keys), spec.image_height,
                                   spec.image_width, enc.cnn_depth, enc.cnn_mults,
                                   enc.cnn_kernel, enc.norm, enc.act, heads.decoder_units,
                                   channels_last)

    def losses(self, feat: Tensor, obs: dict[str, Tensor]) -> dict[str, Tensor]:
        """Negative log-likelihood (up to constants) per sample and key: {key: [N]}."""
        out: dict[str, Tensor] = {}
        if self.vec_keys:
            pred = self.mlp(feat).float().split(self.vec_sizes, -1)
            for key, p in zip(self.vec_keys, pred):
                target = obs[key].float()
                target = symlog(target) if self.symlog else target
                out[key] = ((p - target) ** 2).sum(-1)
        if self.img_keys:
            pred = self.cnn(feat).float()
            target = _concat_images(obs, self.img_keys).float() / 255.0 - 0.5
            err = ((pred - target) ** 2).sum((-3, -2))
            for i, key in enumerate(self.img_keys):
                out[key] = err[..., 3 * i:3 * i + 3].sum(-1)
        return out


class QueryEncoder(nn.Module):
    """The encoded goal / query q^theta (eq. 5): [learnable goal, MLP(goal), CNN(goal image)]."""

    def __init__(self, spec: RobotSpec, cfg: QueryConfig, enc: EncoderConfig) -> None:
        super().__init__()
        self.img_keys = tuple(cfg.goal_image_keys)
        missing = [k for k in self.img_keys if k not in spec.image_keys]
        if missing:
            raise ValueError(f"query.goal_image_keys {missing} are not cameras of this robot "
                             f"(cameras: {list(spec.image_keys)})")
        self.use_goal = bool(cfg.goal_vector and spec.goal_dim)
        self.out_size = cfg.learnable_dim
        if cfg.learnable_dim:
            self.learnable = nn.Parameter(0.1 * torch.randn(cfg.learnable_dim))
        if self.use_goal:
            self.goal_mlp = MLP(spec.goal_dim, cfg.units, cfg.layers, norm=enc.norm, act=enc.act)
            self.out_size += self.goal_mlp.out_size
        if self.img_keys:
            self.goal_cnn = ConvEncoder(3 * len(self.img_keys), spec.image_height,
                                        spec.image_width, cfg.cnn_depth, enc.cnn_mults,
                                        enc.cnn_kernel, enc.norm, enc.act)
            self.goal_proj = nn.Linear(self.goal_cnn.out_size, cfg.units)
            self.out_size += cfg.units
        if self.out_size == 0:
            raise ValueError("the query encoder has no inputs: set query.learnable_dim > 0 or "
                             "give the robot a goal vector or goal image")

    def forward(self, obs: dict[str, Tensor], batch: int) -> Tensor:
        parts = []
        if hasattr(self, "learnable"):
            parts.append(self.learnable.expand(batch, -1))
        if self.use_goal:
            parts.append(self.goal_mlp(symlog(obs["goal"].float())))
        if self.img_keys:
            parts.append(self.goal_proj(self.goal_cnn(_concat_images(obs, self.img_keys))))
        return torch.cat(parts, -1) if len(parts) > 1 else parts[0]
