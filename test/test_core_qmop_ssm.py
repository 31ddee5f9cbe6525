"""QMoP-SSM (paper eq. 2-6): shapes, gradients, resets, mixture weights, both cores/posteriors."""

import itertools

import pytest
import torch

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.model.networks import FusedGRU, GRUCore
from myoe_agent.core.model.qmop_ssm import QMoPSSM

B, T, E, Q, A = 3, 9, 10, 6, 2
VARIANTS = list(itertools.product(["filter", "absolute"], ["dreamer", "torch_gru"],
                                  ["shared", "separate"]))


def make_ssm(posterior="absolute", core="torch_gru", pref="shared", latent="discrete",
             preference=True) -> QMoPSSM:
    torch.manual_seed(0)
    cfg = load_config("tiny", overrides={
        "ssm.posterior": posterior, "ssm.core": core, "ssm.preference_core": pref,
        "ssm.latent": latent, "ssm.preference": preference}).ssm
    return QMoPSSM(cfg, E, Q, A)


def inputs():
    g = torch.Generator().manual_seed(1)
    embed = torch.randn(B, T, E, generator=g, requires_grad=True)
    action = torch.rand(B, T, A, generator=g) * 2 - 1
    query = torch.randn(B, T, Q, generator=g)
    first = torch.zeros(B, T, dtype=torch.bool)
    first[:, 0] = True
    first[1, 4] = True
    return embed, action, query, first


@pytest.mark.parametrize("posterior, core, pref", VARIANTS)
def test_observe_and_imagine_shapes_and_gradients(posterior, core, pref):
    ssm = make_ssm(posterior, core, pref)
    embed, action, query, first = inputs()
    seq = ssm.observe(embed, action, query, first, ssm.initial(B, "cpu"),
                      torch.Generator().manual_seed(0))
    raw, feat, d = ssm.latent.raw_size, ssm.latent.feature_size, ssm.cfg.deter
    assert seq["deter"].shape == (B, T, d) and seq["stoch"].shape == (B, T, feat)
    for key in ("post", "prior", "ppost", "pprior"):
        assert seq[key].shape == (B, T, raw), key
    assert seq["pstoch"].shape == (B, T, feat)
    assert ssm.policy_features(seq).shape == (B, T, ssm.policy_size)
    loss = sum(seq[k].float().pow(2).mean() for k in ("post", "prior", "ppost", "pprior"))
    loss.backward()
    assert embed.grad.abs().sum() > 0
    unused = [n for n, p in ssm.named_parameters() if p.grad is None]
    assert not unused, f"no gradient reaches {unused}"
    start = {k: v.detach() for k, v in ssm.final_state(seq).items()}
    ctx = ssm.imagine_context(query[:, -1])
    n = start["deter"].shape[0]
    noise = ssm.latent.noise((n,), None, embed)
    new, raws = ssm.imagine_step(start, action[:, -1], ctx, noise, noise)
    assert new["deter"].shape == (n, d) and raws["pprior"].shape == (n, raw)


@pytest.mark.parametrize("posterior, core", [("absolute", "torch_gru"), ("absolute", "dreamer"),
                                             ("filter", "dreamer")])
def test_observe_deter_follows_the_core_with_resets(posterior, core):
    """h_t = f(h_{t-1}, s_{t-1}, a_{t-1}), all three zero where an episode starts."""
    ssm = make_ssm(posterior, core)
    embed, action, query, first = inputs()
    with torch.no_grad():
        seq = ssm.observe(embed, action, query, first, ssm.initial(B, "cpu"), None)
        h, s = torch.zeros(B, ssm.cfg.deter), torch.zeros(B, ssm.latent.feature_size)
        for t in range(T):
            keep = (~first[:, t]).float()[:, None]
            h = ssm.core(h * keep, s * keep, action[:, t] * keep)
            torch.testing.assert_close(seq["deter"][:, t], h, atol=1e-5, rtol=1e-4)
            h, s = seq["deter"][:, t], seq["stoch"][:, t]


def test_fused_gru_sequence_equals_stepping_with_resets():
    torch.manual_seed(0)
    gru = FusedGRU(8, 5, 3)
    stoch, cond = torch.randn(4, 12, 5), torch.randn(4, 12, 3)
    first = torch.zeros(4, 12, dtype=torch.bool)
    first[0, 0] = first[1, 5] = first[1, 9] = first[3, 11] = True
    h0 = torch.randn(4, 8)
    out = gru.sequence(stoch, cond, h0, first)
    h = h0
    for t in range(12):
        h = gru.step(h * (~first[:, t]).float()[:, None], stoch[:, t], cond[:, t])
        torch.testing.assert_close(out[:, t], h, atol=1e-5, rtol=1e-4)


def test_dreamer_core_sequence_equals_stepping():
    torch.manual_seed(0)
    core = GRUCore(8, 5, 3, 6, blocks=2)
    stoch, cond = torch.randn(2, 6, 5), torch.randn(2, 6, 3)
    first = torch.zeros(2, 6, dtype=torch.bool)
    first[1, 3] = True
    out = core.sequence(stoch, cond, torch.zeros(2, 8), first)
    h = torch.zeros(2, 8)
    for t in range(6):
        h = core(h * (~first[:, t]).float()[:, None], stoch[:, t], cond[:, t])
    torch.testing.assert_close(out[:, -1], h)


def test_mixture_weights_sum_to_one_and_respond_to_the_query():
    ssm = make_ssm()
    query = torch.randn(5, Q, requires_grad=True)
    weights = ssm.mixture_weights(query)
    assert weights.shape == (5, ssm.cfg.mixture)
    torch.testing.assert_close(weights.sum(-1), torch.ones(5))
    other = ssm.mixture_weights(query.detach() + 3.0 * torch.randn(5, Q))
    assert (weights - other).abs().max() > 1e-3
    weights[:, 0].sum().backward()
    assert query.grad.abs().sum() > 0


def test_mixed_prior_is_the_weighted_sum_of_components():
    ssm = make_ssm()
    head = ssm.pprior
    a = torch.randn(4, head.net.lin_a.in_features)
    b = torch.randn(4, Q)
    one_hot = torch.tensor([[1.0, 0.0]] * 4)
    comps = head.net(a, b).unflatten(-1, (head.mixture, head.raw))
    torch.testing.assert_close(head(a, b, one_hot), comps[:, 0])
    torch.testing.assert_close(head(a, b, torch.full((4, 2), 0.5)), comps.mean(1))


def test_gaussian_latents_and_no_preference_branch():
    ssm = make_ssm(latent="gaussian")
    embed, action, query, first = inputs()
    seq = ssm.observe(embed, action, query, first, ssm.initial(B, "cpu"), None)
    assert seq["stoch"].shape == (B, T, ssm.cfg.stoch)
    plain = make_ssm(preference=False)
    seq = plain.observe(embed, action, query, first, plain.initial(B, "cpu"), None)
    assert "pstoch" not in seq and plain.policy_size == plain.rep_size
