"""Two-hot symlog reward and value heads (heads.reward_loss / heads.value_loss "twohot") and the
replay value loss (behaviour.repval_scale): the encoding by hand, the heads' fit of returns of
-200, the switch between head classes, and where the replay value loss's gradient goes."""

import math

import numpy as np
import pytest
import torch

from myoe_agent.core.conf.config import PRESETS, RECIPES, load_config
from myoe_agent.core.model import twohot
from myoe_agent.core.model.returns import replay_returns
from myoe_agent.core.model.scalar_heads import MSEHead, TwoHotHead
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec(robot="test", task="t", state_dim=5, action_dim=3,
                 action_low=(-2.0, 0.0, -1.0), action_high=(2.0, 1.0, 1.0), goal_dim=2)
TWOHOT = {"heads.value_loss": "twohot", "heads.reward_loss": "twohot"}
REPVAL = {**TWOHOT, "behaviour.repval_scale": 0.3}
BINS5 = twohot.symlog_bins(5, 2.0)  # -2, -1, 0, 1, 2 in symlog space


def test_reference_bins_are_symmetric_and_span_plus_minus_20_in_symlog_space():
    bins = twohot.symlog_bins(255, 20.0)
    assert bins[0] == -20.0 and bins[-1] == 20.0 and bins[127] == 0.0
    torch.testing.assert_close(bins, -bins.flip(0), rtol=0, atol=0)


def test_encode_decode_round_trip():
    bins = twohot.symlog_bins(255, 20.0)
    y = torch.tensor([-200.0, -2.0, -0.37, 0.0, 0.5, 3.0, 1234.5])
    target = twohot.encode(y, bins)
    torch.testing.assert_close(target.sum(-1), torch.ones(len(y)))
    assert ((target > 0).sum(-1) <= 2).all()
    # logits log(p) give back p, so the head that predicts the target decodes to y
    torch.testing.assert_close(twohot.decode(torch.log(target), bins), y, rtol=1e-4, atol=1e-5)


def test_a_value_on_a_bin_edge_is_one_hot():
    for k in range(5):
        y = torch.tensor(math.copysign(math.expm1(abs(BINS5[k].item())), BINS5[k].item()))
        expected = torch.zeros(5)
        expected[k] = 1.0
        torch.testing.assert_close(twohot.encode(y, BINS5), expected, rtol=0, atol=1e-5)
    assert twohot.encode(torch.tensor(0.0), BINS5).tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]


def test_a_value_between_bins_splits_its_weight_by_distance():
    y = torch.expm1(torch.tensor(0.25))  # symlog 0.25
    torch.testing.assert_close(twohot.encode(y, BINS5), torch.tensor([0, 0, 0.75, 0.25, 0]))
    y = -torch.expm1(torch.tensor(1.5))  # symlog -1.5: halfway between -2 and -1
    torch.testing.assert_close(twohot.encode(y, BINS5), torch.tensor([0.5, 0.5, 0, 0, 0]))
    # outside the bins: clipped to the last one
    assert twohot.encode(torch.tensor(1e6), BINS5).tolist() == [0.0, 0.0, 0.0, 0.0, 1.0]


def test_a_zero_initialised_head_predicts_exactly_zero():
    bins = twohot.symlog_bins(255, 20.0)
    assert twohot.decode(torch.zeros(3, 255), bins).tolist() == [0.0, 0.0, 0.0]


def test_the_loss_is_the_cross_entropy_to_the_two_hot_target():
    logits = torch.randn(4, 5, generator=torch.Generator().manual_seed(0))
    y = torch.tensor([-3.0, 0.1, 2.0, 100.0])
    expected = -(twohot.encode(y, BINS5) * torch.log_softmax(logits, -1)).sum(-1)
    torch.testing.assert_close(twohot.loss(logits, y, BINS5), expected)
    # minimal (the target's entropy) where the head predicts the target
    target = twohot.encode(y, BINS5)
    logits = torch.log(target.clamp(min=1e-12))
    entropy = -(target * logits).sum(-1)
    torch.testing.assert_close(twohot.loss(logits, y, BINS5), entropy)


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("recipe", sorted(RECIPES))
def test_the_options_are_off_by_default(preset, recipe):
    config = load_config(preset, "myoe", recipe=recipe)
    assert config.heads.value_loss == "mse" and config.heads.reward_loss == "mse"
    assert config.behaviour.repval_scale == 0.0


@pytest.mark.parametrize("agent_name", ["myoe", "dreamer_bc"])
def test_the_options_switch_the_head_classes(agent_name):
    plain = Agent(load_config("tiny", agent_name), SPEC).model
    assert type(plain.ac.value) is MSEHead and type(plain.wm.reward) is MSEHead
    assert plain.ac.value.net[-1].out_features == 1 and plain.wm.reward.net[-1].out_features == 1
    model = Agent(load_config("tiny", agent_name, TWOHOT), SPEC).model
    assert type(model.ac.value) is TwoHotHead and type(model.ac.slow_value) is TwoHotHead
    assert type(model.wm.reward) is TwoHotHead
    assert model.ac.value.net[-1].out_features == 255
    assert model.wm.reward.net[-1].out_features == 255
    only_value = Agent(load_config("tiny", agent_name, {"heads.value_loss": "twohot"}),
                       SPEC).model
    assert type(only_value.ac.value) is TwoHotHead and type(only_value.wm.reward) is MSEHead


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_twohot_heads_change_the_parameter_count_by_their_output_layers_only(preset):
    """Off (the default), the counts of test_core_ppo_bc's per-preset comparison are today's;
    on, the reward and value heads each have bins - 1 more outputs (the target network's copy
    is not trained and not counted)."""
    counts = {}
    for name, overrides in (("mse", {}), ("twohot", TWOHOT)):
        agent = Agent(load_config(preset, "myoe", overrides), SPEC)
        counts[name] = agent.parameter_counts()
    heads = load_config(preset).heads
    extra = (heads.twohot_bins - 1) * (heads.units + 1)
    assert counts["twohot"]["total"] - counts["mse"]["total"] == 2 * extra
    assert counts["twohot"]["value"] - counts["mse"]["value"] == extra
    assert counts["twohot"]["reward"] - counts["mse"]["reward"] == extra
    assert counts["twohot"]["acting"] == counts["mse"]["acting"]


def fit_constant(value_loss: str, target: float, steps: int) -> float:
    """The cpu preset's critic (its sizes, optimiser, eq. 12 loss and target network), fitted
    by Adam to a constant return on fixed random features; its mean prediction after `steps`
    updates."""
    config = load_config("cpu", overrides={"heads.value_loss": value_loss})
    torch.manual_seed(0)
    ac = Agent(config, SPEC).model.ac
    feat = torch.randn(32, ac.value.net[0].in_features,
                       generator=torch.Generator().manual_seed(1))
    ret = torch.full((32,), target)
    optim = torch.optim.Adam(ac.value.parameters(), lr=config.optim.lr, eps=config.optim.eps)
    for _ in range(steps):
        out, _, slow = ac.critic(feat)
        loss = ac.value_loss(out, ret, slow).mean()
        optim.zero_grad()
        loss.backward()
        optim.step()
        ac.after_update(True)  # V' follows V
    with torch.no_grad():
        return float(ac.value.mean(ac.value(feat)).mean())


def test_the_twohot_critic_fits_returns_of_minus_200_where_the_mse_critic_does_not():
    """Returns of success - 1 summed over action repeat 2 at discount 0.99 are about -200, and
    a 40,000-step run has ~1,500 updates. Here the twohot critic reached -196 (seeds 0-2: -194
    to -198; -113 after 1,000 updates, the target network's term slows it: -195 after 800
    without it) and the mse one -73."""
    steps = 1500
    twohot_fit = fit_constant("twohot", -200.0, steps)
    mse_fit = fit_constant("mse", -200.0, steps)
    assert abs(twohot_fit + 200.0) < 20.0, twohot_fit
    assert abs(mse_fit + 200.0) > 100.0, mse_fit


def test_the_twohot_reward_head_is_trained_by_its_cross_entropy():
    model = Agent(load_config("tiny", "myoe", TWOHOT), SPEC).model
    feat = torch.randn(6, model.wm.ssm.rep_size)
    reward = torch.tensor([0.0, -2.0, 0.0, 1.0, -2.0, 0.0])
    out = model.wm.reward(feat)
    torch.testing.assert_close(model.wm.reward.loss(out, reward),
                               twohot.loss(out, reward, model.wm.reward.bins))
    assert model.wm.reward_value(feat).tolist() == [0.0] * 6  # zero-initialised


def test_replay_returns_by_hand():
    """One row of 5 replayed steps, an episode ending at step 2 (not terminal: boot there) and a
    terminal step 4; gamma 0.9, lambda 0.5."""
    reward = torch.tensor([[0.0, 1.0, 2.0, 3.0, 4.0]])
    boot = torch.tensor([[10.0, 20.0, 30.0, 40.0, 50.0]])
    last = torch.tensor([[False, False, True, False, True]])
    term = torch.tensor([[False, False, False, False, True]])
    valid = torch.ones(1, 5, dtype=torch.bool)
    ret, weight = replay_returns(reward, boot, last, term, valid, 0.9, 0.5)
    g3 = 4.0 + 0.0  # step 4 is terminal
    g2 = 3.0 + 0.9 * (0.5 * 40.0 + 0.5 * g3)  # a return of step 2 (weight 0: it is last)
    g1 = 2.0 + 0.9 * 30.0  # step 2 ends the episode: bootstrap from it alone
    g0 = 1.0 + 0.9 * (0.5 * 20.0 + 0.5 * g1)
    torch.testing.assert_close(ret, torch.tensor([[g0, g1, g2, g3]]))
    assert weight.tolist() == [[1.0, 1.0, 0.0, 1.0]]


def test_replay_returns_stop_at_the_padding():
    reward = torch.tensor([[0.0, 1.0, 2.0, 99.0]])
    boot = torch.tensor([[10.0, 20.0, 30.0, float("nan")]])
    valid = torch.tensor([[True, True, True, False]])
    flags = torch.zeros(1, 4, dtype=torch.bool)
    ret, weight = replay_returns(reward, boot, flags, flags, valid, 0.9, 0.5)
    g1 = 2.0 + 0.9 * 30.0  # the last real row ends the sequence
    g0 = 1.0 + 0.9 * (0.5 * 20.0 + 0.5 * g1)
    torch.testing.assert_close(ret[:, :2], torch.tensor([[g0, g1]]))
    assert weight.tolist() == [[1.0, 1.0, 0.0]]


def repval_model(agent_name="myoe", **overrides):
    config = load_config("tiny", agent_name, {**REPVAL, **overrides})
    agent = Agent(config, SPEC, seed=0)
    with torch.no_grad():  # a trained-looking critic, so gradients reach its inputs
        agent.model.ac.value.net[-1].weight.normal_(0.0, 0.1, generator=torch.Generator()
                                                    .manual_seed(3))
    return agent


def repval_grads(agent: Agent) -> dict[str, bool]:
    tensors = agent.batch_tensors(random_batch(SPEC, 4, 16))
    losses, metrics = agent.model.losses(tensors, torch.Generator().manual_seed(0))
    assert torch.isfinite(metrics["repval/return"])
    agent.model.zero_grad(set_to_none=True)
    losses["repval"].backward()
    return {name: p.grad is not None and bool(p.grad.abs().sum() > 0)
            for name, p in agent.model.named_parameters()}


@pytest.mark.parametrize("agent_name", ["myoe", "dreamer_bc"])
def test_repval_is_a_critic_loss_on_replayed_states_whose_gradient_reaches_the_critic_only(
        agent_name):
    agent = repval_model(agent_name)
    assert agent.model.loss_scales()["repval"] == 0.3
    assert "repval" not in Agent(load_config("tiny", agent_name, TWOHOT), SPEC).model \
        .loss_scales()
    grads = repval_grads(agent)
    reached = {name for name, hit in grads.items() if hit}
    assert reached and all(name.startswith("ac.value.") for name in reached), reached
    assert any(name.startswith("ac.value.net.0") for name in reached)  # the whole critic
    # DreamerV3's repval_grad: the option lets it train the world model's states too
    grads = repval_grads(repval_model(agent_name, **{"behaviour.repval_grad_to_model": True}))
    assert any(hit for name, hit in grads.items() if name.startswith("wm.ssm."))


def test_repval_bootstraps_from_the_imagination_returns():
    """With every replayed state an imagination start (the reference), the returns' bootstrap
    is the imagination's G_0: a critic of 0, rewards of 0 and lambda 0 give returns of gamma
    times the imagined ones, not 0."""
    agent = Agent(load_config("tiny", "myoe", {**REPVAL, "behaviour.lam": 0.0}), SPEC)
    batch = random_batch(SPEC, 4, 16)
    batch["reward"][:] = 0.0
    tensors = agent.batch_tensors(batch)
    feat = torch.zeros(4, 16, agent.model.wm.ssm.rep_size)
    start = torch.full((64,), -5.0)
    _, metrics = agent.model.ac.replay_value_loss(feat, tensors, start, torch.arange(64))
    assert metrics["repval/return"] == pytest.approx(-5.0 * agent.config.behaviour.discount,
                                                     rel=1e-5)
    _, metrics = agent.model.ac.replay_value_loss(feat, tensors, start[:0], torch.arange(0))
    assert metrics["repval/return"] == 0.0  # no imagination starts: the critic's 0


@pytest.mark.parametrize("recipe", sorted(RECIPES))
@pytest.mark.parametrize("agent_name", ["myoe", "dreamer_bc"])
def test_an_update_with_twohot_heads_and_repval_trains_the_critic(agent_name, recipe):
    agent = Agent(load_config("tiny", agent_name, REPVAL, recipe), SPEC, seed=0)
    before = {k: v.clone() for k, v in agent.model.state_dict().items()}
    metrics = agent.train(random_batch(SPEC, 4, 16), random_batch(SPEC, 4, 16, seed=1))
    assert metrics["skipped"] == 0.0 and all(np.isfinite(v) for v in metrics.values())
    assert metrics["loss/repval"] > 0.0
    key = f"ac.value.net.{len(agent.model.ac.value.net) - 1}.weight"
    assert not torch.equal(agent.model.state_dict()[key], before[key])
    pre = agent.pretrain(random_batch(SPEC, 4, 16, expert_fraction=1.0))
    assert pre["loss/repval"] == 0.0  # no imagination in pretraining
