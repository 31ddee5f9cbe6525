"""Distributions of the latent states and of the policy, computed in float32.

Latents are one-hot categoricals with unimix and straight-through samples (DreamerV3, the
default) or diagonal Gaussians. Every distribution is built from a flat "raw" parameter vector,
so a mixture of M components (paper eq. 5) is a weighted sum of raw vectors. Random draws take an
explicit torch.Generator, so an agent's randomness is its own and resumes from a checkpoint.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

Tensor = torch.Tensor


def symlog(x: Tensor) -> Tensor:
    return torch.sign(x) * torch.log1p(torch.abs(x))


def symexp(x: Tensor) -> Tensor:
    return torch.sign(x) * torch.expm1(torch.abs(x))


def softmax(x: Tensor) -> Tensor:
    """Softmax over the last axis. torch's CPU kernel is slow for a short last axis (2.5 ms for
    [1024, 16, 8] here, forward alone); over the second-to-last axis of the transposed view it
    is 6x faster forward and backward, so short axes go that way."""
    if x.shape[-1] > 64 or x.dim() < 2:
        return torch.softmax(x, -1)
    return torch.softmax(x.transpose(-1, -2), -2).transpose(-1, -2)


def uniform(shape: tuple[int, ...], generator: torch.Generator | None, like: Tensor) -> Tensor:
    return torch.rand(shape, generator=generator, device=like.device, dtype=torch.float32)


def gumbel(shape: tuple[int, ...], generator: torch.Generator | None, like: Tensor) -> Tensor:
    u = uniform(shape, generator, like).clamp_(1e-20, 1.0 - 1e-7)
    return -torch.log(-torch.log(u))


def normal(shape: tuple[int, ...], generator: torch.Generator | None, like: Tensor) -> Tensor:
    return torch.randn(shape, generator=generator, device=like.device, dtype=torch.float32)


class Categoricals:
    """`stoch` independent categoricals of `classes` classes: logits [..., stoch, classes]."""

    def __init__(self, logits: Tensor | None, unimix: float = 0.0) -> None:
        if logits is None:  # filled in by detached()
            return
        logits = logits.float()
        probs = softmax(logits)
        if unimix:
            probs = (1.0 - unimix) * probs + unimix / logits.shape[-1]
        self.probs = probs
        self.log_probs = torch.log(probs)

    def detached(self) -> Categoricals:
        """The same distribution without gradients (stop-gradient)."""
        out = Categoricals(None)
        out.probs, out.log_probs = self.probs.detach(), self.log_probs.detach()
        return out

    def sample(self, generator: torch.Generator | None) -> Tensor:
        """One-hot sample with straight-through gradients to the probabilities."""
        return self.sample_with(gumbel(self.probs.shape, generator, self.probs))

    def sample_with(self, noise: Tensor) -> Tensor:
        """Gumbel-max sample for pre-drawn Gumbel noise of the same shape. The one-hot is the
        position of the maximum (ties have probability zero with continuous noise), which is
        3x faster on CPU than argmax + one_hot for a short class axis."""
        z = self.log_probs.detach() + noise
        onehot = (z == z.amax(-1, keepdim=True)).to(self.probs.dtype)
        if not self.probs.requires_grad:
            return onehot
        return onehot + (self.probs - self.probs.detach())

    def mode(self) -> Tensor:
        index = torch.argmax(self.probs, -1)
        onehot = F.one_hot(index, self.probs.shape[-1]).to(self.probs.dtype)
        return onehot + self.probs - self.probs.detach()

    def entropy(self) -> Tensor:
        return -(self.probs * self.log_probs).sum((-2, -1))

    def kl(self, other: Categoricals) -> Tensor:
        return (self.probs * (self.log_probs - other.log_probs)).sum((-2, -1))

    def params(self) -> Tensor:
        """Flat parameters used by the preference distance (eq. 4f): the probabilities."""
        return self.probs.flatten(-2)


class Gaussian:
    """Diagonal Gaussian latent; raw [..., 2 * size] holds mean and pre-softplus std."""

    def __init__(self, raw: Tensor | None, min_std: float = 0.1) -> None:
        if raw is None:  # filled in by detached()
            return
        mean, std = raw.float().chunk(2, -1)
        self.mean = mean
        self.std = F.softplus(std) + min_std

    def detached(self) -> Gaussian:
        out = Gaussian(None)
        out.mean, out.std = self.mean.detach(), self.std.detach()
        return out

    def sample(self, generator: torch.Generator | None) -> Tensor:
        return self.sample_with(normal(self.mean.shape, generator, self.mean))

    def sample_with(self, noise: Tensor) -> Tensor:
        return self.mean + self.std * noise

    def mode(self) -> Tensor:
        return self.mean

    def entropy(self) -> Tensor:
        return (0.5 * math.log(2 * math.pi * math.e) + torch.log(self.std)).sum(-1)

    def kl(self, other: Gaussian) -> Tensor:
        var, ovar = self.std ** 2, other.std ** 2
        return (torch.log(other.std / self.std) + (var + (self.mean - other.mean) ** 2)
                / (2 * ovar) - 0.5).sum(-1)

    def params(self) -> Tensor:
        return self.mean


class LatentSpace:
    """Sizes and constructor of one latent kind, from the SSM config."""

    def __init__(self, latent: str, stoch: int, classes: int, unimix: float,
                 min_std: float) -> None:
        if latent not in ("discrete", "gaussian"):
            raise ValueError(f"latent must be 'discrete' or 'gaussian', got {latent!r}")
        self.discrete = latent == "discrete"
        self.stoch, self.classes = stoch, classes
        self.unimix, self.min_std = unimix, min_std
        self.raw_size = stoch * classes if self.discrete else 2 * stoch
        self.feature_size = stoch * classes if self.discrete else stoch

    def dist(self, raw: Tensor) -> Categoricals | Gaussian:
        if self.discrete:
            return Categoricals(raw.unflatten(-1, (self.stoch, self.classes)), self.unimix)
        return Gaussian(raw, self.min_std)

    def flat(self, sample: Tensor) -> Tensor:
        """A sample as a flat feature vector [..., feature_size]."""
        return sample.flatten(-2) if self.discrete else sample

    def noise(self, lead: tuple[int, ...], generator: torch.Generator | None,
              like: Tensor) -> Tensor:
        """Pre-drawn noise for `sample_with`: Gumbel [*lead, stoch, classes] or normal."""
        if self.discrete:
            return gumbel(lead + (self.stoch, self.classes), generator, like)
        return normal(lead + (self.stoch,), generator, like)

    def sample_with(self, raw: Tensor, noise: Tensor) -> Tensor:
        """A flat sample of dist(raw) for pre-drawn noise (straight-through / reparameterised)."""
        return self.flat(self.dist(raw).sample_with(noise))


def _normal_pdf(z: Tensor) -> Tensor:
    return torch.exp(-0.5 * z ** 2) / math.sqrt(2.0 * math.pi)


class BoundedNormal:
    """The policy: a Normal whose mean is squashed to [-1, 1] and whose std is bounded
    (DreamerV3's bounded normal). Samples are not clipped; the agent clips what it emits."""

    def __init__(self, raw: Tensor, min_std: float = 0.1, max_std: float = 1.0) -> None:
        mean, std = raw.float().chunk(2, -1)
        self.mean = torch.tanh(mean)
        self.std = (max_std - min_std) * torch.sigmoid(std + 2.0) + min_std

    def sample(self, generator: torch.Generator | None) -> Tensor:
        """Reparameterised sample (gradients reach mean and std)."""
        return self.sample_with(normal(self.mean.shape, generator, self.mean))

    def sample_with(self, noise: Tensor) -> Tensor:
        return self.mean + self.std * noise

    def mode(self) -> Tensor:
        return self.mean

    def clipped_mean(self, std: Tensor | None = None) -> Tensor:
        """E[clip(a, -1, 1)] for a ~ N(mean, std^2), in closed form: the mean of the actions
        the agent emits, which the agent clips (`std` replaces the policy's, e.g. detached)."""
        std = self.std if std is None else std
        lo, hi = (-1.0 - self.mean) / std, (1.0 - self.mean) / std
        cdf_lo, cdf_hi = torch.special.ndtr(lo), torch.special.ndtr(hi)
        return (-cdf_lo + (1.0 - cdf_hi) + self.mean * (cdf_hi - cdf_lo)
                + std * (_normal_pdf(lo) - _normal_pdf(hi)))

    def log_prob(self, value: Tensor) -> Tensor:
        z = (value.float() - self.mean) / self.std
        return (-0.5 * z ** 2 - torch.log(self.std) - 0.5 * math.log(2 * math.pi)).sum(-1)

    def entropy(self) -> Tensor:
        return (0.5 * math.log(2 * math.pi * math.e) + torch.log(self.std)).sum(-1)
