"""Building blocks: MLP, block-diagonal GRU core, CNN image encoder and decoder."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

Tensor = torch.Tensor


def activation(name: str) -> nn.Module:
    return {"silu": nn.SiLU, "elu": nn.ELU, "relu": nn.ReLU, "gelu": nn.GELU,
            "tanh": nn.Tanh}[name]()


class RMSNorm(nn.RMSNorm):
    """nn.RMSNorm that normalises a bf16 input (CPU autocast) in fp32 and casts back.

    torch's RMSNorm given a bf16 input with its fp32 weight warns that it cannot dispatch to
    the fused implementation and runs slower than in fp32; its backward then costs most: on
    [1024, 8, 768] forward plus backward took 91 ms that way, 48 ms in fp32 and cast back
    (67 ms with the weight cast to bf16 instead). The result is the fp32 norm rounded once to
    bf16. An input of the weight's dtype (fp32 training) takes nn.RMSNorm's own call unchanged.
    """

    def forward(self, x: Tensor) -> Tensor:
        weight = self.weight
        if weight is None or x.dtype == weight.dtype:
            return F.rms_norm(x, self.normalized_shape, weight, self.eps)
        return F.rms_norm(x.to(weight.dtype), self.normalized_shape, weight,
                          self.eps).to(x.dtype)


def norm_layer(name: str, size: int) -> nn.Module:
    if name == "layer":  # takes a bf16 input with its fp32 weight in its fused kernel
        return nn.LayerNorm(size, eps=1e-3)
    if name == "rms":
        return RMSNorm(size, eps=1e-4)
    return nn.Identity()


class MLP(nn.Module):
    """`layers` x (Linear, norm, act), then an optional linear output scaled by `out_scale`
    (0 gives a zero-initialised head, as DreamerV3 does for reward and value)."""

    def __init__(self, inp: int, units: int, layers: int, out: int | None = None,
                 norm: str = "layer", act: str = "silu", out_scale: float = 1.0) -> None:
        super().__init__()
        mods: list[nn.Module] = []
        size = inp
        for _ in range(layers):
            mods += [nn.Linear(size, units, bias=norm == "none"), norm_layer(norm, units),
                     activation(act)]
            size = units
        if out is not None:
            head = nn.Linear(size, out)
            with torch.no_grad():
                head.weight.mul_(out_scale)
                head.bias.zero_()
            mods.append(head)
            size = out
        self.net = nn.Sequential(*mods)
        self.out_size = size

    def forward(self, x: Tensor) -> Tensor:
        return self.net(x)


class BlockLinear(nn.Module):
    """A linear map applied per block: [..., blocks, inp] -> [..., blocks, out]."""

    def __init__(self, blocks: int, inp: int, out: int) -> None:
        super().__init__()
        self.blocks = blocks
        bound = 1.0 / math.sqrt(inp)
        self.weight = nn.Parameter(torch.empty(blocks, inp, out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.zeros(blocks, out))

    def forward(self, x: Tensor) -> Tensor:
        if self.blocks == 1:
            return F.linear(x, self.weight[0].t(), self.bias[0])
        return torch.einsum("...gi,gio->...go", x, self.weight) + self.bias


class GRUCore(nn.Module):
    """GRU over h with a DreamerV3-style input and gating: the input x = act(norm(W_s s +
    W_c c)) of the stochastic state s and a conditioning c (the action, or the goal query for
    the separate preference core); `blocks` block-diagonal gate layers over [h_block, x];
    normalised gates, update bias -1. project(c) can be computed ahead for a whole sequence."""

    def __init__(self, deter: int, stoch: int, cond: int, hidden: int, blocks: int = 1,
                 norm: str = "layer", act: str = "silu") -> None:
        super().__init__()
        self.deter, self.blocks = deter, blocks
        self.inp_stoch = nn.Linear(stoch, hidden, bias=False)
        self.inp_cond = nn.Linear(cond, hidden)
        self.inp_norm, self.inp_act = norm_layer(norm, hidden), activation(act)
        per_block = deter // blocks
        self.gates = BlockLinear(blocks, per_block + hidden, 3 * per_block)
        self.norm = norm_layer(norm, 3 * per_block)

    def project(self, cond: Tensor) -> Tensor:
        return self.inp_cond(cond)

    def step(self, deter: Tensor, stoch: Tensor, cond_proj: Tensor) -> Tensor:
        x = self.inp_act(self.inp_norm(self.inp_stoch(stoch) + cond_proj))
        g = self.blocks
        if g == 1:
            x = self.norm(self.gates(torch.cat([deter, x.to(deter.dtype)], -1)))
        else:
            grouped = deter.unflatten(-1, (g, self.deter // g))
            x = x.unsqueeze(-2).expand(*x.shape[:-1], g, -1).to(deter.dtype)
            x = self.norm(self.gates(torch.cat([grouped, x], -1))).flatten(-2)
        reset, cand, update = self._split(x)
        cand = torch.tanh(torch.sigmoid(reset) * cand)
        update = torch.sigmoid(update - 1.0).to(deter.dtype)
        return torch.lerp(deter, cand.to(deter.dtype), update)

    def _split(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if self.blocks == 1:
            return x.chunk(3, -1)
        parts = x.unflatten(-1, (self.blocks, 3, -1))  # per block: reset, cand, update
        return tuple(parts.select(-2, i).flatten(-2) for i in range(3))

    def forward(self, deter: Tensor, stoch: Tensor, cond: Tensor) -> Tensor:
        return self.step(deter, stoch, self.project(cond))

    def sequence(self, stoch: Tensor, cond: Tensor, deter0: Tensor, is_first: Tensor) -> Tensor:
        """As FusedGRU.sequence, as a loop over time."""
        cond = self.project(cond)
        keep = (~is_first).to(deter0.dtype).unsqueeze(-1)
        deter, outs = deter0, []
        for t in range(is_first.shape[1]):
            deter = self.step(deter * keep[:, t], stoch[:, t], cond[:, t])
            outs.append(deter)
        return torch.stack(outs, 1)


class FusedGRU(nn.Module):
    """torch's GRU over [s, c] (one native call per sequence), with episode starts inside a
    sequence: every row is cut into segments at its resets and the segments run as one padded
    batch, each from its own initial state."""

    def __init__(self, deter: int, stoch: int, cond: int) -> None:
        super().__init__()
        self.deter = deter
        self.gru = nn.GRU(stoch + cond, deter, batch_first=True)

    def project(self, cond: Tensor) -> Tensor:
        return cond

    def step(self, deter: Tensor, stoch: Tensor, cond: Tensor) -> Tensor:
        g = self.gru
        x = torch.cat([stoch.float(), cond.float()], -1)
        return torch.gru_cell(x, deter.float(), g.weight_ih_l0, g.weight_hh_l0, g.bias_ih_l0,
                              g.bias_hh_l0)

    def forward(self, deter: Tensor, stoch: Tensor, cond: Tensor) -> Tensor:
        return self.step(deter, stoch, cond)

    def sequence(self, stoch: Tensor, cond: Tensor, deter0: Tensor, is_first: Tensor) -> Tensor:
        """h_t for t = 0..T-1 from inputs [s_{t-1}, c_{t-1}] [B, T, ...] (zero where an episode
        starts) and h_{-1} = deter0 [B, D]; h_{t-1} is zero where is_first[:, t]."""
        b, t_len = is_first.shape
        x = torch.cat([stoch.float(), cond.float()], -1)
        starts = is_first.clone()
        starts[:, 0] = True
        flat = starts.flatten()
        seg = torch.cumsum(flat.long(), 0) - 1  # segment of every (b, t), row-major
        first_index = torch.nonzero(flat).squeeze(-1)  # where each segment starts
        pos = torch.arange(b * t_len, device=x.device) - first_index[seg]
        lengths = torch.diff(torch.cat([first_index, first_index.new_tensor([b * t_len])]))
        n_seg, longest = first_index.numel(), int(lengths.max())
        padded = x.new_zeros(n_seg, longest, x.shape[-1])
        padded = padded.index_put((seg, pos), x.flatten(0, 1))
        carry = (~is_first[:, 0]).float().unsqueeze(-1) * deter0.float()  # row starts
        h0 = deter0.new_zeros(n_seg, self.deter, dtype=torch.float32)
        h0 = h0.index_copy(0, seg[torch.arange(b, device=x.device) * t_len], carry)
        out, _ = self.gru(padded, h0.unsqueeze(0))
        return out[seg, pos].reshape(b, t_len, self.deter)


class SplitMLP(nn.Module):
    """MLP([a, b]) with one hidden layer whose b-part, W_b b, can be computed ahead for a whole
    sequence (the observation embedding of a posterior). With a = 0 it is MLP(b)."""

    def __init__(self, a: int, b: int, hidden: int, out: int, norm: str = "layer",
                 act: str = "silu") -> None:
        super().__init__()
        self.lin_a = nn.Linear(a, hidden, bias=False) if a else None
        self.lin_b = nn.Linear(b, hidden)
        self.norm, self.act = norm_layer(norm, hidden), activation(act)
        self.out = nn.Linear(hidden, out)

    def pre(self, b: Tensor) -> Tensor:
        return self.lin_b(b)

    def step(self, a: Tensor, pre: Tensor) -> Tensor:
        x = pre if self.lin_a is None else self.lin_a(a) + pre
        return self.out(self.act(self.norm(x)))

    def forward(self, a: Tensor, b: Tensor) -> Tensor:
        return self.step(a, self.pre(b))


class ChannelNorm(nn.Module):
    """LayerNorm over the channels of an NCHW tensor (free in channels-last memory)."""

    def __init__(self, name: str, channels: int) -> None:
        super().__init__()
        self.norm = norm_layer(name, channels)

    def forward(self, x: Tensor) -> Tensor:
        return self.norm(x.permute(0, 2, 3, 1)).permute(0, 3, 1, 2)


class ConvEncoder(nn.Module):
    """uint8 images [N, H, W, C] -> features [N, F], one stride-2 conv per depth."""

    def __init__(self, channels: int, height: int, width: int, depth: int,
                 mults: tuple[int, ...], kernel: int = 4, norm: str = "layer",
                 act: str = "silu", channels_last: bool = True) -> None:
        super().__init__()
        self.channels_last = channels_last
        factor = 2 ** len(mults)
        if height % factor or width % factor:
            raise ValueError(f"image size {height}x{width} must be divisible by {factor} for "
                             f"{len(mults)} stride-2 convolutions")
        mods: list[nn.Module] = []
        size = channels
        for mult in mults:
            mods += [nn.Conv2d(size, depth * mult, kernel, 2, padding=(kernel - 1) // 2),
                     ChannelNorm(norm, depth * mult), activation(act)]
            size = depth * mult
        self.net = nn.Sequential(*mods)
        self.out_size = size * (height // factor) * (width // factor)

    def forward(self, images: Tensor) -> Tensor:
        x = images.permute(0, 3, 1, 2).float() / 255.0 - 0.5  # NHWC memory: channels last
        if not self.channels_last:
            x = x.contiguous()
        return self.net(x).flatten(1)


class ConvDecoder(nn.Module):
    """Features [N, F] -> images [N, H, W, C] in [-0.5, 0.5] (targets: pixels / 255 - 0.5)."""

    def __init__(self, inp: int, channels: int, height: int, width: int, depth: int,
                 mults: tuple[int, ...], kernel: int = 4, norm: str = "layer",
                 act: str = "silu", hidden: int = 0, channels_last: bool = True) -> None:
        super().__init__()
        self.channels_last = channels_last
        factor = 2 ** len(mults)
        self.min_shape = (depth * mults[-1], height // factor, width // factor)
        # features -> the smallest feature map, through a `hidden`-unit bottleneck if given
        self.project = MLP(inp, hidden, 1 if hidden else 0, math.prod(self.min_shape),
                           norm=norm, act=act)
        mods: list[nn.Module] = [ChannelNorm(norm, self.min_shape[0]), activation(act)]
        depths = [depth * m for m in reversed(mults)][1:] + [channels]
        size = self.min_shape[0]
        for i, out in enumerate(depths):
            mods.append(nn.ConvTranspose2d(size, out, kernel, 2, padding=(kernel - 1) // 2))
            if i < len(depths) - 1:
                mods += [ChannelNorm(norm, out), activation(act)]
            size = out
        self.net = nn.Sequential(*mods)

    def forward(self, feat: Tensor) -> Tensor:
        x = self.project(feat).unflatten(-1, self.min_shape)
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return self.net(x).permute(0, 2, 3, 1)
