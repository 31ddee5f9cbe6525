"""LAIfO: shapes and gradients, no expert actions in any loss, the discriminator separates expert
from agent transitions and rewards expert-like ones, gradient penalty, checkpoints, acting
weights, camera-only robots."""

import numpy as np
import pytest
import torch

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.model.laifo import (
    Discriminator,
    LAIfOModel,
    discriminator_loss,
    imitation_reward,
)
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch, random_observation
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec(robot="test", task="t", state_dim=4, action_dim=2,
                 action_low=(-1.0, -1.0), action_high=(1.0, 1.0), goal_dim=2)


def make_agent(seed=0, spec=SPEC, **overrides) -> Agent:
    return Agent(load_config("tiny", "laifo", overrides), spec, seed=seed)


def observation(batch=2, seed=0):
    return random_observation(SPEC, batch, seed)


def toy_batch(seed: int, batch: int = 8, length: int = 16):
    """Half the rows expert: the state walks steadily toward +x; half agent: it jitters in
    place. Same goal, same start distribution, so only the transitions tell them apart."""
    out = random_batch(SPEC, batch, length, seed=seed, expert_fraction=0.0)
    rng = np.random.default_rng(seed)
    out["is_first"][:] = False
    out["is_first"][:, 0] = True
    out["is_last"][:] = False
    expert = np.arange(batch) < batch // 2
    out["is_expert"][:] = expert[:, None]
    start = rng.normal(0, 0.3, (batch, 1, 4))
    steps = np.where(expert[:, None, None], np.array([0.2, 0.0, 0.0, 0.0]),
                     rng.normal(0, 0.05, (batch, length, 4)))
    out["state"] = (start + np.cumsum(steps, 1)).astype(np.float32)
    out["goal"][:] = 1.0
    out["reward"][:] = 0.0
    return out


def test_losses_have_shapes_and_gradients():
    agent = make_agent()
    assert isinstance(agent.model, LAIfOModel) and agent.model.disc_mode == "vector"
    action, state = agent.act(observation(), None, "train")
    assert action.shape == (2, 2) and state["deter"].shape == (2, 0)
    batch = agent.batch_tensors(random_batch(SPEC, 4, 16, expert_fraction=0.5))
    losses, metrics = agent.model.losses(batch, agent._train_gen)
    assert set(losses) == set(agent.model.loss_scales()) == {"policy", "value", "disc"}
    assert all(v.shape == () and torch.isfinite(v) for v in losses.values())
    assert {"ail/d_expert", "ail/d_agent", "ail/reward_agent"} <= set(metrics)
    sum(losses.values()).backward()
    for name in ("discriminator", "policy", "value"):
        grads = [p.grad for p in getattr(agent.model, name).parameters()]
        assert all(g is not None and torch.isfinite(g).all() for g in grads), name
        assert any(g.abs().sum() > 0 for g in grads), name


def test_no_expert_action_reaches_any_loss():
    agent = make_agent()
    batch = random_batch(SPEC, 4, 16, expert_fraction=0.5)
    other = {k: v.copy() for k, v in batch.items()}
    rows = other["is_expert"]
    other["action"][rows] = np.random.default_rng(5).uniform(-1, 1, other["action"][rows].shape)
    assert rows.any() and not np.array_equal(other["action"], batch["action"])
    a, _ = agent.model.losses(agent.batch_tensors(batch), torch.Generator().manual_seed(0))
    b, _ = agent.model.losses(agent.batch_tensors(other), torch.Generator().manual_seed(0))
    for key in a:
        assert torch.equal(a[key], b[key]), key


@pytest.mark.parametrize("penalty", [10.0, 0.0])
def test_the_discriminator_separates_expert_from_agent_transitions_and_rewards_the_expert(
        penalty):
    """With the default gradient penalty D is kept smooth (about 1-Lipschitz: moderate
    probabilities, a bounded reward) but still tells the two apart; without it, it saturates."""
    agent = make_agent(**{"optim.lr": 3e-3, "ail.grad_penalty": penalty})
    for i in range(60):
        agent.train(toy_batch(i))
    held_out = agent.batch_tensors(toy_batch(1000))
    with torch.no_grad():
        x = agent.model.disc_features(held_out, None)
        logits = agent.model.discriminator(torch.cat([x[:, :-1], x[:, 1:]], -1))
    d, reward = torch.sigmoid(logits), imitation_reward(logits)
    expert = held_out["is_expert"][:, :-1]
    accuracy = 0.5 * float((d[expert] > 0.5).float().mean() + (d[~expert] < 0.5).float().mean())
    assert accuracy > 0.85
    assert reward[expert].mean() > 1.5 * reward[~expert].mean()
    if penalty == 0.0:
        assert d[expert].mean() > 0.7 and d[~expert].mean() < 0.3


def test_discriminator_loss_and_gradient_penalty():
    logits = torch.tensor([2.0, -1.0])
    expected = torch.nn.functional.softplus(-logits[0]) + torch.nn.functional.softplus(
        logits[1])
    torch.testing.assert_close(discriminator_loss(logits[:1], logits[1:]), expected)
    assert discriminator_loss(logits[:0], logits[1:]) == torch.nn.functional.softplus(
        logits[1])  # no expert transitions in the batch: the agent term alone
    torch.testing.assert_close(imitation_reward(torch.tensor(0.0)), torch.log(torch.tensor(2.0)))
    disc = Discriminator(3, 16, 1, "none", "relu")
    with torch.no_grad():  # a linear f with ||grad|| = 1 has no penalty
        disc.net = torch.nn.Linear(6, 1)
        disc.net.weight.copy_(torch.tensor([[0.6, 0.8, 0.0, 0.0, 0.0, 0.0]]))
    gen = torch.Generator().manual_seed(0)
    penalty = disc.gradient_penalty(torch.randn(5, 6), torch.randn(7, 6), gen)
    assert float(penalty.detach()) == pytest.approx(0.0, abs=1e-10)
    with torch.no_grad():
        disc.net.weight.mul_(3.0)
    assert float(disc.gradient_penalty(torch.randn(5, 6), torch.randn(7, 6), gen).detach()) \
        == pytest.approx(4.0, rel=1e-5)
    assert float(disc.gradient_penalty(torch.randn(0, 6), torch.randn(7, 6), gen)) == 0.0


def test_task_reward_is_added_to_the_imitation_reward():
    batch = random_batch(SPEC, 2, 8, expert_fraction=0.5)
    batch["reward"][:] = 1.0
    rewards = {}
    for task in (0.0, 2.0):
        agent = make_agent(**{"ail.task_reward": task})
        tensors = agent.batch_tensors(batch)
        rewards[task], _, _ = agent.model.transition_rewards(
            tensors, torch.zeros(2, 8, 0), torch.ones(2, 7, dtype=torch.bool),
            torch.Generator().manual_seed(0))
    torch.testing.assert_close(rewards[2.0] - rewards[0.0], torch.full((2, 7), 2.0))


def test_acting_weights_round_trip_without_the_discriminator():
    learner, actor = make_agent(seed=0), make_agent(seed=1)
    learner.train(random_batch(SPEC, 4, 16, expert_fraction=0.5))
    weights = learner.acting_weights()
    assert not any(k.startswith(("discriminator.", "value.", "critic_encoder.", "old_"))
                   for k in weights)
    actor.load_acting_weights(weights)
    obs = observation()
    np.testing.assert_array_equal(learner.act(obs, None, "eval")[0],
                                  actor.act(obs, None, "eval")[0])


def test_camera_only_robot_uses_the_latent_discriminator():
    spec = RobotSpec(robot="test", task="t", state_dim=0, action_dim=2,
                     action_low=(-1.0, -1.0), action_high=(1.0, 1.0), camera_names=("front",),
                     image_height=16, image_width=16)
    agent = make_agent(spec=spec, **{"encoder.cnn_mults": [1, 2]})
    assert agent.model.disc_mode == "latent"
    metrics = agent.train(random_batch(spec, 2, 6, expert_fraction=0.5))
    assert metrics["skipped"] == 0.0
    with pytest.raises(ValueError, match="cameras only"):
        make_agent(spec=spec, **{"encoder.cnn_mults": [1, 2], "ail.disc_input": "vector"})
