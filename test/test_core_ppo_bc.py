"""PPO-BC: shapes and gradients, the BC pull, PPO's clip, the proximal-policy snapshot, GAE over
replayed sequences with padding and episode ends, checkpoints, acting weights, sizes."""

import math

import numpy as np
import pytest
import torch

from myoe_agent.core.conf.config import PRESETS, load_config
from myoe_agent.core.model.ppo_bc import (
    PPOBCModel,
    clipped_surrogate,
    sequence_gae,
    valid_rows,
    valid_transitions,
)
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch, random_observation
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec(robot="test", task="t", state_dim=5, action_dim=3,
                 action_low=(-2.0, 0.0, -1.0), action_high=(2.0, 1.0, 1.0), goal_dim=2)


def make_agent(seed=0, spec=SPEC, **overrides) -> Agent:
    return Agent(load_config("tiny", "ppo_bc", overrides), spec, seed=seed)


def observation(batch=2, seed=0):
    return random_observation(SPEC, batch, seed)


def test_losses_have_shapes_and_gradients():
    agent = make_agent()
    assert isinstance(agent.model, PPOBCModel)
    action, state = agent.act(observation(), None, "train")
    assert action.shape == (2, 3) and state["deter"].shape == (2, 0)
    batch = agent.batch_tensors(random_batch(SPEC, 4, 16))
    losses, metrics = agent.model.losses(batch, agent._train_gen)
    assert set(losses) == set(agent.model.loss_scales()) == {"policy", "value", "bc"}
    assert all(v.shape == () and torch.isfinite(v) for v in losses.values())
    sum(losses.values()).backward()
    for name in ("actor_encoder", "policy", "value"):
        grads = [p.grad for p in getattr(agent.model, name).parameters()]
        assert all(g is not None and torch.isfinite(g).all() for g in grads), name
        assert any(g.abs().sum() > 0 for g in grads), name
    assert all(p.grad is None for p in agent.model.old_policy.parameters())  # pi_old frozen
    assert metrics["ppo/ratio"] == pytest.approx(1.0)  # pi_old == pi before any update


def test_bc_term_pulls_the_policy_mean_toward_expert_actions():
    target = np.array([1.5, 0.8, -0.5], np.float32)  # in the spec's bounds
    batch = random_batch(SPEC, 4, 16, expert_fraction=1.0)
    batch["action"][:] = target
    batch["reward"][:] = 0.0
    # BC alone: expert rows stay out of the PPO terms
    agent = make_agent(**{"ppo.rl_on_expert": False, "ppo.bc_scale": 1.0})
    obs = {k: batch[k][:, 3] for k in ("state", "goal")}

    def error():
        return float(np.abs(agent.act(obs, None, "eval")[0] - target).mean())

    before = error()
    for _ in range(40):
        agent.train(batch)
    assert error() < 0.5 * before


@pytest.mark.parametrize("log_ratio, advantage, blocked", [
    (math.log(1.5), 1.0, True),  # ratio above 1 + eps, advantage wants more: clipped
    (math.log(1.5), -1.0, False),  # ratio above 1 + eps, advantage wants less: still pulls
    (math.log(0.5), -1.0, True),  # ratio below 1 - eps, advantage wants less: clipped
    (math.log(0.5), 1.0, False),
    (math.log(1.05), 1.0, False),  # inside the trust region
    (math.log(0.95), -1.0, False),
])
def test_the_clip_stops_the_gradient_outside_the_trust_region(log_ratio, advantage, blocked):
    logp = torch.zeros(3, requires_grad=True)
    old = torch.full((3,), -log_ratio)
    surrogate = clipped_surrogate(logp, old, torch.full((3,), advantage), eps=0.2)
    surrogate.sum().backward()
    if blocked:
        assert torch.equal(logp.grad, torch.zeros(3))
        np.testing.assert_allclose(surrogate.detach(), (1.2 if advantage > 0 else 0.8)
                                   * advantage, rtol=1e-6)
    else:
        assert (logp.grad.abs() > 0).all()


def test_the_dual_clip_bounds_stale_actions_with_negative_advantage():
    """A negative-advantage action pi finds 5x likelier than pi_old did: plain PPO's term is
    5 A and keeps growing; the dual clip caps it at c A = -3 and stops its gradient; below c
    it changes nothing."""
    for log_ratio, capped in ((math.log(5.0), True), (math.log(2.0), False)):
        logp = torch.zeros(2, requires_grad=True)
        old = torch.full((2,), -log_ratio)
        surrogate = clipped_surrogate(logp, old, torch.full((2,), -1.0), 0.2, dual_clip=3.0)
        surrogate.sum().backward()
        if capped:
            np.testing.assert_allclose(surrogate.detach(), -3.0)
            assert torch.equal(logp.grad, torch.zeros(2))
        else:
            np.testing.assert_allclose(surrogate.detach(), -2.0, rtol=1e-6)
            assert (logp.grad < 0).all()
    huge = clipped_surrogate(torch.zeros(1), torch.full((1,), -1e4), torch.ones(1), 0.2)
    assert torch.isfinite(huge).all()  # log-ratio capped: no overflow


def test_pi_old_is_a_snapshot_refreshed_every_n_applied_updates():
    agent = make_agent(**{"ppo.snapshot_every": 3})
    model = agent.model

    def same():
        return all(torch.equal(a, b) for a, b in zip(model.old_policy.parameters(),
                                                     model.policy.parameters()))

    assert same()
    metrics = []
    for i in range(2):
        metrics.append(agent.train(random_batch(SPEC, 4, 16, seed=i)))
        assert not same() and int(model.since_snapshot) == i + 1  # pi moved, pi_old stayed
    assert metrics[0]["ppo/ratio"] == pytest.approx(1.0)  # the first step: pi == pi_old
    assert metrics[1]["ppo/ratio"] != 1.0
    agent.train(random_batch(SPEC, 4, 16, seed=2))
    assert same() and int(model.since_snapshot) == 0  # refreshed at the third update
    agent.train(random_batch(SPEC, 4, 16, seed=9))
    assert not same() and int(model.since_snapshot) == 1


def test_valid_rows_and_transitions_follow_padding_and_episode_ends():
    first = torch.zeros(1, 8, dtype=torch.bool)
    last = torch.zeros(1, 8, dtype=torch.bool)
    first[0, 0], last[0, 2], first[0, 5], last[0, 6] = True, True, True, True
    batch = {"is_first": first, "is_last": last}
    rows = valid_rows(batch)
    assert rows.tolist() == [[True, True, True, False, False, True, True, False]]
    batch["valid"] = torch.tensor([[True] * 7 + [False]])
    trans = valid_transitions(batch, valid_rows(batch))
    assert trans.tolist() == [[True, True, False, False, False, True, False]]


def test_sequence_gae_cuts_at_unused_transitions():
    values = torch.tensor([[1.0, 2.0, 3.0, 4.0, 5.0]])
    rewards = torch.tensor([[0.0, 1.0, 9.0, 0.5]])
    used = torch.tensor([[True, True, False, True]])
    terminal = torch.tensor([[False, True, False, False]])
    adv, ret = sequence_gae(rewards, values, terminal, used, discount=0.9, lam=0.5)
    # k=3: 0.5 + 0.9*5 - 4; k=2 unused: 0; k=1 terminal: 1 - 2; k=0: 0 + 0.9*2 - 1 + 0.45*A_1
    expected = [0.8 + 0.45 * -1.0, -1.0, 0.0, 0.5 + 4.5 - 4.0]
    np.testing.assert_allclose(adv[0], expected, rtol=1e-6)
    np.testing.assert_allclose(ret, adv + values[:, :-1])


def test_padded_rows_change_nothing():
    """A batch whose tail is padding gives the losses of the same batch cut to its real rows."""
    batch = random_batch(SPEC, 2, 12, seed=3)
    batch["is_first"][:] = False
    batch["is_first"][:, 0] = True
    batch["is_last"][:] = False
    batch["is_last"][:, 7] = True
    batch["is_expert"][:] = True
    padded = {k: v.copy() for k, v in batch.items()}
    for v in padded.values():
        v[:, 8:] = 0
    padded["valid"] = np.arange(12)[None].repeat(2, 0) < 8
    short = {k: v[:, :8] for k, v in batch.items()}
    agent = make_agent()
    a, _ = agent.model.losses(agent.batch_tensors(padded), None)
    b, _ = agent.model.losses(agent.batch_tensors(short), None)
    for key in a:
        torch.testing.assert_close(a[key], b[key], msg=key)


def test_checkpoint_of_another_agent_is_refused(tmp_path):
    """(Bit-for-bit resume, with the policy snapshot, is in test_core_agent.py.)"""
    agent = make_agent()
    agent.train(random_batch(SPEC, 4, 16, seed=0))
    path = tmp_path / "agent.ckpt"
    agent.save_checkpoint(path)
    with pytest.raises(ValueError, match="another agent config"):
        Agent.load_checkpoint(path, SPEC, config=load_config("tiny", "laifo"))


def test_acting_weights_round_trip():
    learner, actor = make_agent(seed=0), make_agent(seed=1)
    learner.train(random_batch(SPEC, 4, 16))
    weights = learner.acting_weights()
    assert weights and all(k.startswith(("actor_encoder.", "policy.")) for k in weights)
    actor.load_acting_weights(weights)
    obs = observation()
    np.testing.assert_array_equal(learner.act(obs, None, "eval")[0],
                                  actor.act(obs, None, "eval")[0])


def test_pixels_only_robot():
    spec = RobotSpec(robot="test", task="t", state_dim=0, action_dim=2,
                     action_low=(-1.0, -1.0), action_high=(1.0, 1.0), camera_names=("front",),
                     image_height=16, image_width=16)
    agent = Agent(load_config("tiny", "ppo_bc", {"encoder.cnn_mults": [1, 2]}), spec)
    metrics = agent.train(random_batch(spec, 2, 6))
    assert metrics["skipped"] == 0.0
    obs = {"image/front": np.zeros((1, 16, 16, 3), np.uint8)}
    assert agent.act(obs, None, "eval")[0].shape == (1, 2)


META_WORLD_LIKE = RobotSpec(robot="mw", task="t", state_dim=39, action_dim=4,
                            action_low=(-1.0,) * 4, action_high=(1.0,) * 4, goal_dim=3)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_parameter_count_is_about_myoes(preset):
    """The paper constrains every agent to about the same size; presets size the MLPs so."""
    pixels = preset in ("pixels_cpu", "paper_12m")
    spec = RobotSpec(**dict(META_WORLD_LIKE.to_dict(), camera_names=("front",) if pixels
                            else ()))
    counts = {}
    for name in ("myoe", "ppo_bc", "laifo"):
        model = Agent(load_config(preset, name), spec).model
        counts[name] = sum(p.numel() for p in model.parameters() if p.requires_grad)
    print(preset, counts)
    for name in ("ppo_bc", "laifo"):
        assert abs(counts[name] / counts["myoe"] - 1.0) < 0.1, (name, counts)
