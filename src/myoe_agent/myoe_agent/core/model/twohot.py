"""Two-hot symlog targets for a scalar head (DreamerV3's reward and critic heads; the reference
implementation's reward and value heads).

A scalar y is represented by a categorical over `n` bins spaced evenly in symlog space over
[-limit, limit] (reference: 255 bins, limit 20, so the bins are exponentially spaced in y). The
target of y is the two-hot vector that puts weight on the two bins around symlog(y) in
proportion to closeness, so that its expected bin is exactly symlog(y); the head is trained by
the cross-entropy of its softmax against that vector, and its prediction is
symexp(sum_i p_i b_i). The loss's gradient does not grow with |y|, so a head fits returns of
-200 as fast as returns of -2, where a squared error's steps scale with the error.
"""

from __future__ import annotations

import torch

from myoe_agent.core.model.distributions import symexp, symlog

Tensor = torch.Tensor


def symlog_bins(n: int, limit: float) -> Tensor:
    """The bin positions b_0 < ... < b_{n-1}, evenly spaced in symlog space over [-limit,
    limit] (float32)."""
    if n < 2 or not limit > 0:
        raise ValueError(f"two-hot bins need n >= 2 and limit > 0, got {n} and {limit}")
    # from integers 2i - (n - 1), so b_i = -b_{n-1-i} exactly (torch.linspace is not symmetric)
    steps = torch.arange(n, dtype=torch.float64) * 2 - (n - 1)
    return (steps * (limit / (n - 1))).to(torch.float32)


def encode(y: Tensor, bins: Tensor) -> Tensor:
    """The two-hot vector [..., n] of symlog(y) [...]: weight (b_{k+1} - x) / (b_{k+1} - b_k)
    on bin k and the rest on bin k + 1 for x = symlog(y) in [b_k, b_{k+1}]; all weight on a
    bin that x equals; x outside the bins is clipped to the first or last one."""
    x = symlog(y.float()).clamp(bins[0], bins[-1])
    below = (torch.bucketize(x, bins, right=True) - 1).clamp(0, len(bins) - 2)
    low, high = bins[below], bins[below + 1]
    upper = ((x - low) / (high - low)).clamp(0.0, 1.0)
    out = torch.zeros(*x.shape, len(bins), dtype=torch.float32, device=x.device)
    out.scatter_(-1, below.unsqueeze(-1), (1.0 - upper).unsqueeze(-1))
    out.scatter_add_(-1, (below + 1).unsqueeze(-1), upper.unsqueeze(-1))
    return out


def expected_bin(probs: Tensor, bins: Tensor) -> Tensor:
    """sum_i p_i b_i, summed from the outside in pairs around the middle, so that a symmetric
    distribution (a zero-initialised head's uniform one) gives exactly 0 in float32."""
    n = len(bins)
    half = n // 2
    weighted = probs * bins
    low, high = weighted[..., :half].flip(-1), weighted[..., n - half:]
    total = (low + high).sum(-1)
    if n % 2:
        total = total + weighted[..., half]
    return total


def decode(logits: Tensor, bins: Tensor) -> Tensor:
    """The head's prediction symexp(sum_i softmax(logits)_i b_i) [...] of logits [..., n]."""
    return symexp(expected_bin(torch.softmax(logits.float(), -1), bins))


def loss(logits: Tensor, y: Tensor, bins: Tensor) -> Tensor:
    """Cross-entropy -sum_i twohot(y)_i log softmax(logits)_i [...] (the negative log-likelihood
    of the target under the head's categorical)."""
    target = encode(y.detach(), bins)
    return -(target * torch.log_softmax(logits.float(), -1)).sum(-1)
