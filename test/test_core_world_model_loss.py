"""Free-energy loss (paper eq. 4a-4f) and mixture objective (eq. 6) of the world model."""

import pytest
import torch

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.model import world_model_loss as wml
from myoe_agent.core.model.distributions import LatentSpace
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch
from myoe_sim_bridge.envs.point_mass import PointMassEnv

PREF_TERMS = ("prefdyn", "prefrep", "dist")


def world_model_losses(rho_value, **overrides):
    overrides.setdefault("wm_loss.free_nats", 0.0)  # no clipping: every KL has a gradient
    spec = PointMassEnv().spec
    agent = Agent(load_config("tiny", overrides=overrides), spec, seed=0)
    batch = random_batch(spec, 3, 8)
    batch["rho"][:] = rho_value
    tensors = agent.batch_tensors(batch)
    wm = agent.model.wm
    losses, _, _ = wm.loss(tensors, wm.ssm.initial(3, "cpu"), torch.Generator().manual_seed(0))
    return wm, losses


def grad_norm(wm, loss) -> float:
    wm.zero_grad()
    loss.backward(retain_graph=True)
    return sum(float(p.grad.abs().sum()) for p in wm.parameters() if p.grad is not None)


@pytest.mark.parametrize("overrides", [{}, {"ssm.preference_core": "separate"},
                                       {"ssm.posterior": "filter", "ssm.core": "dreamer"},
                                       {"wm_loss.distance": "mse"}, {"wm_loss.distance": "l1"}])
def test_without_success_mask_the_preference_terms_give_zero_gradient(overrides):
    wm, losses = world_model_losses(0.0, **overrides)
    for term in PREF_TERMS:
        assert grad_norm(wm, losses[term].mean()) == 0.0, term
    wm, losses = world_model_losses(-0.7, **overrides)  # failed episodes: m_t = 0 too
    for term in PREF_TERMS:
        assert grad_norm(wm, losses[term].mean()) == 0.0, term
    wm, losses = world_model_losses(0.7, **overrides)
    for term in PREF_TERMS:
        assert grad_norm(wm, losses[term].mean()) > 0.0, term


def test_reference_contrast_pushes_away_on_failures():
    wm, losses = world_model_losses(-0.7, **{"wm_loss.distance_form": "reference"})
    assert grad_norm(wm, losses["dist"].mean()) > 0.0
    wm, losses = world_model_losses(0.0, **{"wm_loss.distance_form": "reference"})
    assert grad_norm(wm, losses["dist"].mean()) == 0.0


def test_loss_terms_have_per_step_shapes():
    _, losses = world_model_losses(0.5)
    assert set(losses) == {"rec", "rew", "con", "dyn", "rep", "mixture", *PREF_TERMS}
    assert all(v.shape == (3, 8) for v in losses.values())


def test_kl_free_nats_and_split():
    lat = LatentSpace("discrete", 4, 4, 0.01, 0.1)
    post = torch.randn(2, 16, requires_grad=True)
    prior = torch.randn(2, 16, requires_grad=True)
    dyn, rep = wml.kl_split(lat, post, prior, free_nats=0.0)
    torch.testing.assert_close(dyn, rep)
    dyn.sum().backward()
    assert post.grad is None and prior.grad.abs().sum() > 0  # dyn trains only the prior
    dyn, _ = wml.kl_split(lat, post, post.detach(), free_nats=1.0)
    torch.testing.assert_close(dyn, torch.ones(2))


@pytest.mark.parametrize("kind", ["mse", "neg_cosine", "l1"])
def test_distance_is_smallest_for_equal_inputs(kind):
    x = torch.rand(4, 12)
    same = wml.distance(x, x, kind)
    other = wml.distance(x, torch.rand(4, 12), kind)
    assert (same < other).all()


def test_mixture_objective_rewards_entropy():
    lat = LatentSpace("discrete", 4, 4, 0.01, 0.1)
    flat = torch.zeros(1, 16)
    peaked = torch.zeros(1, 16)
    peaked[0, ::4] = 20.0
    gen = torch.Generator().manual_seed(0)
    for l2 in ("sample", "logits"):
        assert wml.mixture_objective(lat, flat, 0.1, l2, gen) < \
            wml.mixture_objective(lat, peaked, 0.1, l2, gen)
