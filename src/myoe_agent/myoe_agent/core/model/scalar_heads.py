"""The scalar heads of the reward (paper eq. 4d, 9) and the value (eq. 12): an MLP whose output
layer starts at zero, read as a prediction (`mean`) and trained by `loss`.

"mse": one output, the prediction itself (or its symexp when trained in symlog space, heads.
reward_loss "symlog_mse"), a squared error. "twohot": the reference implementation's (and
DreamerV3's) categorical over symlog-spaced bins, trained by the cross-entropy against two-hot
targets (core/model/twohot.py). The zero-initialised output predicts 0 either way.
"""

from __future__ import annotations

import torch

from myoe_agent.core.conf.config import HeadsConfig
from myoe_agent.core.model import twohot
from myoe_agent.core.model.distributions import symexp, symlog
from myoe_agent.core.model.networks import MLP

Tensor = torch.Tensor


class MSEHead(MLP):
    """weight * (pred - y)^2, on symlog(y) when `symlog_space`."""

    def __init__(self, inp: int, heads: HeadsConfig, weight: float = 1.0,
                 symlog_space: bool = False) -> None:
        super().__init__(inp, heads.units, heads.layers, 1, norm=heads.norm, act=heads.act,
                         out_scale=0.0)
        self.weight, self.symlog_space = weight, symlog_space

    def mean(self, out: Tensor) -> Tensor:
        pred = out.squeeze(-1).float()
        return symexp(pred) if self.symlog_space else pred

    def loss(self, out: Tensor, y: Tensor) -> Tensor:
        target = y.float()
        if self.symlog_space:
            target = symlog(target)
        return self.weight * (out.squeeze(-1).float() - target) ** 2


class TwoHotHead(MLP):
    """Logits over heads.twohot_bins symlog-spaced bins; -log p(twohot(y))."""

    def __init__(self, inp: int, heads: HeadsConfig) -> None:
        super().__init__(inp, heads.units, heads.layers, heads.twohot_bins, norm=heads.norm,
                         act=heads.act, out_scale=0.0)
        self.register_buffer("bins", twohot.symlog_bins(heads.twohot_bins, heads.twohot_limit),
                             persistent=False)

    def mean(self, out: Tensor) -> Tensor:
        return twohot.decode(out, self.bins)

    def loss(self, out: Tensor, y: Tensor) -> Tensor:
        return twohot.loss(out, y, self.bins)


def reward_head(inp: int, heads: HeadsConfig) -> MSEHead | TwoHotHead:
    """The shared reward head of heads.reward_loss."""
    if heads.reward_loss == "twohot":
        return TwoHotHead(inp, heads)
    return MSEHead(inp, heads, symlog_space=heads.reward_loss == "symlog_mse")


def value_head(inp: int, heads: HeadsConfig) -> MSEHead | TwoHotHead:
    """The critic of heads.value_loss; "mse" is 0.5 (V - y)^2, as eq. 12 has been written here."""
    if heads.value_loss == "twohot":
        return TwoHotHead(inp, heads)
    return MSEHead(inp, heads, weight=0.5)
