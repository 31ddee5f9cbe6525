"""Latent and policy distributions: unimix, straight-through samples, KL, entropy, log-prob."""

import math

import torch

from myoe_agent.core.model.distributions import BoundedNormal, Categoricals, Gaussian, LatentSpace


def test_unimix_keeps_every_class_possible():
    logits = torch.tensor([[[100.0, 0.0, 0.0, 0.0]]])
    probs = Categoricals(logits, unimix=0.01).probs
    assert probs.min() >= 0.01 / 4 - 1e-7
    torch.testing.assert_close(probs.sum(-1), torch.ones(1, 1))


def test_categorical_sample_is_one_hot_with_straight_through_gradient():
    logits = torch.randn(3, 5, 4, requires_grad=True)
    gen = torch.Generator().manual_seed(0)
    sample = Categoricals(logits, 0.01).sample(gen)
    torch.testing.assert_close(sample.detach().sum(-1), torch.ones(3, 5))
    assert set(sample.detach().unique().tolist()) <= {0.0, 1.0}
    (sample * torch.randn_like(sample)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_categorical_samples_follow_the_probabilities():
    probs = torch.tensor([0.7, 0.2, 0.1])
    dist = Categoricals(torch.log(probs).expand(20000, 1, 3), 0.0)
    freq = dist.sample(torch.Generator().manual_seed(1)).mean((0, 1))
    torch.testing.assert_close(freq, probs, atol=0.02, rtol=0)


def test_categorical_kl_and_entropy():
    a = Categoricals(torch.randn(2, 3, 4))
    b = Categoricals(torch.randn(2, 3, 4))
    torch.testing.assert_close(a.kl(a), torch.zeros(2))
    assert (a.kl(b) > 0).all()
    uniform = Categoricals(torch.zeros(1, 3, 4))
    torch.testing.assert_close(uniform.entropy(), torch.tensor([3 * math.log(4)]))


def test_gaussian_matches_torch():
    raw = torch.randn(4, 6)
    other = torch.randn(4, 6)
    g, h = Gaussian(raw, 0.1), Gaussian(other, 0.1)
    tg = torch.distributions.Normal(g.mean, g.std)
    th = torch.distributions.Normal(h.mean, h.std)
    torch.testing.assert_close(g.kl(h), torch.distributions.kl_divergence(tg, th).sum(-1))
    torch.testing.assert_close(g.entropy(), tg.entropy().sum(-1))


def test_bounded_normal_mean_and_log_prob():
    raw = torch.randn(5, 4) * 3
    d = BoundedNormal(raw, 0.1, 1.0)
    assert d.mean.abs().max() <= 1.0 and (d.std >= 0.1).all() and (d.std <= 1.0).all()
    x = torch.randn(5, 2)
    expected = torch.distributions.Normal(d.mean, d.std).log_prob(x).sum(-1)
    torch.testing.assert_close(d.log_prob(x), expected)


def test_latent_space_sizes_and_noise():
    disc = LatentSpace("discrete", 4, 3, 0.01, 0.1)
    assert disc.raw_size == 12 and disc.feature_size == 12
    gauss = LatentSpace("gaussian", 5, 0, 0.0, 0.1)
    assert gauss.raw_size == 10 and gauss.feature_size == 5
    like = torch.zeros(1)
    assert disc.noise((2, 7), None, like).shape == (2, 7, 4, 3)
    sample = gauss.sample_with(torch.zeros(2, 7, 10), gauss.noise((2, 7), None, like))
    assert sample.shape == (2, 7, 5)
