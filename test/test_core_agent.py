"""The agent API: act, train, acting weights, checkpoints, baselines, non-finite updates."""

import numpy as np
import pytest
import torch

from myoe_agent.core.conf.config import AGENTS, load_config
from myoe_agent.core.data.checkpoint import CheckpointError
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch, random_observation
from myoe_robot_interface.spec import RobotSpec
from myoe_sim_bridge.envs.point_mass import PointMassEnv

SPEC = RobotSpec(robot="test", task="t", state_dim=5, action_dim=3,
                 action_low=(-2.0, 0.0, -1.0), action_high=(2.0, 1.0, 1.0), goal_dim=2)


def make_agent(agent="myoe", seed=0, spec=SPEC, **overrides) -> Agent:
    return Agent(load_config("tiny", agent, overrides), spec, seed=seed)


def observation(spec=SPEC, batch=2, seed=0, first=True):
    return random_observation(spec, batch, seed, first)


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_act_gives_actions_within_bounds_and_eval_is_deterministic(name):
    agent = make_agent(name)
    action, state = agent.act(observation(), None, "train")
    assert action.shape == (2, 3) and action.dtype == np.float32
    assert (action >= np.array(SPEC.action_low)).all()
    assert (action <= np.array(SPEC.action_high)).all()
    action, state = agent.act(observation(first=False), state, "train")
    a, _ = agent.act(observation(first=False), state, "eval")
    b, _ = agent.act(observation(first=False), state, "eval")
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_act_drawn_gives_the_sample_before_the_clip_to_the_bounds(name):
    """The action an episode keeps is the policy's draw; the one emitted is it clipped to the
    spec's bounds. An untrained policy's std is wide, so of 256 draws some fall outside."""
    agent = make_agent(name)
    action, drawn, _ = agent.act_drawn(observation(batch=256), None, "train")
    np.testing.assert_array_equal(action, SPEC.clip_action(drawn))
    if name != "mbc_vae":  # the VAE acts on its decoder's mode, within the bounds
        assert (drawn != action).any()
    moded, moded_drawn, _ = agent.act_drawn(observation(batch=256), None, "eval")
    np.testing.assert_array_equal(moded, moded_drawn)  # the mode lies within the bounds


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_one_pass_acts_each_row_in_its_own_mode(name):
    """A batch of envs where some evaluate (core.model.explore): the eval rows are the policy's
    deterministic actions, the train rows sampled, all in one agent.act."""
    agent = make_agent(name)
    obs = observation(batch=4)
    for key, value in obs.items():  # four copies of one observation
        obs[key] = np.repeat(value[:1], 4, axis=0)
    deterministic, _ = agent.act(obs, None, "eval")
    mixed, _ = agent.act(obs, None, ["eval", "train", "eval", "train"])
    np.testing.assert_allclose(mixed[[0, 2]], deterministic[[0, 2]], rtol=1e-6, atol=1e-6)
    if name != "mbc_vae":  # the VAE acts on its decoder's mode in either mode
        assert not np.allclose(mixed[1], deterministic[1]), "a train row samples"
    with pytest.raises(ValueError, match="2 modes for a batch of 4"):
        agent.act(obs, None, ["eval", "train"])
    with pytest.raises(ValueError, match="mode must be"):
        agent.act(obs, None, ["eval", "explore", "eval", "eval"])


@pytest.mark.parametrize("recipe", ["bootstrap", "paper"])
@pytest.mark.parametrize("name", sorted(AGENTS))
def test_train_runs_one_update_and_returns_finite_metrics(name, recipe):
    agent = Agent(load_config("tiny", name, {"runtime.positive_update": "separate"}, recipe),
                  SPEC, seed=0)
    before = {k: v.clone() for k, v in agent.model.state_dict().items()}
    batch = random_batch(SPEC, 4, 16)
    metrics = agent.train(batch, random_batch(SPEC, 4, 16, seed=1))
    assert agent.step == 1 and metrics["skipped"] == 0.0
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert "loss/total" in metrics and "positive/loss/total" in metrics
    changed = [k for k, v in agent.model.state_dict().items() if not torch.equal(v, before[k])]
    assert changed


def test_loss_terms_match_the_configured_scales():
    metrics = make_agent().train(random_batch(SPEC, 4, 16))
    losses = {k[len("loss/"):] for k in metrics if k.startswith("loss/")} - {"total"}
    assert losses == {"rec", "rew", "con", "dyn", "rep", "prefdyn", "prefrep", "dist",
                      "mixture", "policy", "value", "expert"}


def test_pixels_and_goal_images():
    spec = RobotSpec(robot="test", task="t", state_dim=0, action_dim=2,
                     action_low=(-1.0, -1.0), action_high=(1.0, 1.0),
                     camera_names=("front", "goal"), image_height=16, image_width=16)
    agent = make_agent(spec=spec, **{"query.goal_image_keys": ["image/goal"],
                                     "encoder.cnn_mults": [1, 2]})
    metrics = agent.train(random_batch(spec, 2, 6))
    assert "recon/image/front" in metrics and "recon/image/goal" not in metrics
    action, _ = agent.act(observation(spec), None, "eval")
    assert action.shape == (2, 2)


def test_bad_inputs_are_refused_with_a_clear_message():
    agent = make_agent()
    obs = observation()
    del obs["goal"]
    with pytest.raises(ValueError, match="'goal'"):
        agent.act(obs)
    with pytest.raises(ValueError, match="mode"):
        agent.act(observation(), None, "explore")
    batch = random_batch(SPEC, 2, 5)
    del batch["rho"]
    with pytest.raises(ValueError, match="rho"):
        agent.train(batch)
    batch = random_batch(SPEC, 2, 5)
    batch["state"] = batch["state"][:, :, :4]
    with pytest.raises(ValueError, match="'state'"):
        agent.train(batch)


def test_non_finite_loss_skips_the_update(caplog):
    agent = make_agent()
    before = {k: v.clone() for k, v in agent.model.state_dict().items()}
    batch = random_batch(SPEC, 2, 6)
    batch["reward"][0, 2] = np.inf
    with caplog.at_level("WARNING"):
        metrics = agent.train(batch)
    assert metrics["skipped"] == 1.0 and agent.skipped_updates == 1
    assert "skipped" in caplog.text
    for key, value in agent.model.state_dict().items():
        assert torch.equal(value, before[key]), key


def test_acting_weights_round_trip_and_mismatches_are_refused():
    learner, actor = make_agent(seed=0), make_agent(seed=1)
    learner.train(random_batch(SPEC, 4, 16))
    weights = learner.acting_weights()
    assert all(v.device.type == "cpu" for v in weights.values())
    assert not any(k.startswith(("model.wm.decoder", "wm.decoder", "ac.value")) for k in weights)
    actor.load_acting_weights(weights)
    obs = observation()
    np.testing.assert_array_equal(learner.act(obs, None, "eval")[0],
                                  actor.act(obs, None, "eval")[0])
    before = actor.acting_weights()
    name = sorted(weights)[0]
    bad = dict(weights, **{name: weights[name][..., :1].clone()})
    with pytest.raises(ValueError, match=name):
        actor.load_acting_weights(bad)
    wrong_dtype = dict(weights, **{name: weights[name].double()})
    with pytest.raises(ValueError, match="float64"):
        actor.load_acting_weights(wrong_dtype)
    with pytest.raises(ValueError, match="missing"):
        actor.load_acting_weights({k: v for k, v in weights.items() if k != name})
    for key, value in actor.acting_weights().items():
        assert torch.equal(value, before[key]), "a refused load changed weights"


TWOHOT_REPVAL = {"heads.value_loss": "twohot", "heads.reward_loss": "twohot",
                 "behaviour.repval_scale": 0.3}


@pytest.mark.parametrize("name, overrides", [("myoe", {}), ("mbc_vae", {}),
                                             ("ppo_bc", {"ppo.snapshot_every": 2}),
                                             ("laifo", {}), ("myoe", TWOHOT_REPVAL)])
def test_checkpoint_resumes_bit_for_bit(tmp_path, name, overrides):
    """(ppo_bc with a policy snapshot every 2 updates: the snapshot is part of the state.)"""
    batches = [random_batch(SPEC, 4, 16, seed=i) for i in range(5)]
    straight = make_agent(name, **overrides)
    for batch in batches:
        straight.train(batch, batch)
    resumed = make_agent(name, **overrides)
    for batch in batches[:2]:
        resumed.train(batch, batch)
    path = tmp_path / "agent.ckpt"
    resumed.save_checkpoint(path)
    resumed = Agent.load_checkpoint(path, SPEC)
    assert resumed.step == 2 and resumed.config_hash == straight.config_hash
    for batch in batches[2:]:
        resumed.train(batch, batch)
    for key, value in straight.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[key]), key
    obs = observation()
    np.testing.assert_array_equal(straight.act(obs, None, "train")[0],
                                  resumed.act(obs, None, "train")[0])


def test_checkpoint_of_another_spec_or_config_is_refused(tmp_path):
    agent = make_agent()
    path = tmp_path / "agent.ckpt"
    agent.save_checkpoint(path)
    with pytest.raises(ValueError, match="another robot spec"):
        Agent.load_checkpoint(path, PointMassEnv().spec)
    with pytest.raises(ValueError, match="another agent config"):
        Agent.load_checkpoint(path, SPEC, config=load_config("tiny", "dreamer_bc"))
    (tmp_path / "junk.ckpt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable"):
        Agent.load_checkpoint(tmp_path / "junk.ckpt", SPEC)


def test_parameter_counts_and_sizes():
    agent = make_agent()
    counts = agent.parameter_counts()
    assert counts["total"] == sum(p.numel() for p in agent.model.parameters()
                                  if p.requires_grad)
    assert 0 < counts["acting"] < counts["total"]
    assert agent.batch_size == 8 and agent.sequence_length == 16
    assert {"action", "rho", "is_expert", "is_first"} <= set(agent.batch_keys())


def test_joint_positive_update_stacks_the_batches():
    agent = make_agent(**{"runtime.positive_update": "joint"})
    metrics = agent.train(random_batch(SPEC, 4, 16), random_batch(SPEC, 4, 16, seed=1))
    assert agent.step == 1 and not any(k.startswith("positive/") for k in metrics)
    with pytest.raises(ValueError, match="one sequence length"):
        agent.train(random_batch(SPEC, 4, 16), random_batch(SPEC, 4, 8))


@pytest.mark.parametrize("agent_name, overrides", [("myoe", {}), ("mbc_rnn", {}),
                                                   ("myoe", TWOHOT_REPVAL)])
def test_padded_rows_of_short_episodes_do_not_enter_the_losses(agent_name, overrides):
    """Replay pads sequences of short episodes (real-robot demos are ~10 steps) and marks the
    padding in `valid`: whatever the padding holds, the losses are those of the real rows."""
    spec = PointMassEnv().spec
    agent = Agent(load_config("tiny", agent_name, overrides), spec, seed=0)
    batch = random_batch(spec, 3, 8)
    batch["is_expert"][:] = True
    valid = np.ones((3, 8), bool)
    valid[1, 5:] = False
    valid[2, 3:] = False

    def losses(columns):
        tensors = agent.batch_tensors(columns)
        out, _ = agent.model.losses(tensors, torch.Generator().manual_seed(0))
        return {k: float(v.detach()) for k, v in out.items()}

    padded = dict(batch, valid=valid)
    reference = losses(padded)
    noisy = {k: v.copy() for k, v in padded.items()}
    rng = np.random.default_rng(1)
    for key, value in noisy.items():
        if key != "valid" and value.dtype.kind == "f":
            value[~valid] = rng.normal(0.0, 5.0, size=value[~valid].shape)
    assert losses(noisy) == pytest.approx(reference, rel=1e-5, abs=1e-6)
    assert losses(batch) != pytest.approx(reference, rel=1e-5, abs=1e-6)  # padding counted
