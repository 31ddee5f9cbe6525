"""The regret-off ablation (agent myoe_noregret) and the regret's forms (behaviour.regret_form,
behaviour.regret_norm, heads.policy_input obs_pref): each changes what it names and nothing
else, and each test fails when its option is off."""

import numpy as np
import pytest
import torch
from test_core_agent import SPEC
from test_core_config import differing_fields
from test_core_preference_regret import H, N, ProbeReward, trajectory

from myoe_agent.core.conf.config import RECIPES, load_config
from myoe_agent.core.model.preference_regret import RegretScale, latent_regret
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch
from myoe_sim_bridge.envs.point_mass import PointMassEnv


def model_for(agent="myoe", **overrides):
    config = load_config("tiny", agent, overrides=overrides)
    model = Agent(config, PointMassEnv().spec, seed=0).model
    model.wm.reward = ProbeReward(model.wm.ssm.cfg.deter)
    return model


@pytest.mark.parametrize("recipe", sorted(RECIPES))
@pytest.mark.parametrize("preset", ["cpu", "tiny"])
def test_noregret_differs_from_myoe_in_the_regret_term_alone(recipe, preset):
    myoe = load_config(preset, "myoe", recipe=recipe)
    ablated = load_config(preset, "myoe_noregret", recipe=recipe)
    assert differing_fields(ablated, myoe) == {"behaviour.regret_scale"}
    assert ablated.behaviour.regret_scale == 0.0 and myoe.behaviour.regret_scale == 1.0
    assert ablated.ssm.preference and ablated.wm_loss.dist > 0  # the branch is still trained


def test_noregret_reward_is_r_o_plus_entropy_and_myoe_is_not():
    rewards = {}
    for agent in ("myoe", "myoe_noregret"):
        model = model_for(agent)
        traj = trajectory(model.wm.ssm, rep_good=[True, False], pref_good=[True, True])
        parts = model.ac.trajectory_rewards(traj, model.wm)
        expected = parts["reward_rep"] + 3e-4 * parts["state_entropy"]
        rewards[agent] = (parts["reward"], expected)
        assert "reward_pref" in parts  # r^p is still read (the probe and metrics see it)
    torch.testing.assert_close(*rewards["myoe_noregret"])
    assert not torch.allclose(*rewards["myoe"])  # the regret acts in myoe


def test_latent_regret_is_zero_where_the_priors_agree_and_grows_apart():
    model = model_for()
    lat = model.wm.ssm.latent
    raw = torch.randn(N, H, lat.raw_size)
    for kind in ("neg_cosine", "mse", "l1"):
        same = latent_regret(lat, raw, raw, kind)
        torch.testing.assert_close(same, torch.zeros(N, H), atol=1e-5, rtol=0)
        near = latent_regret(lat, raw, raw + 0.1 * torch.randn_like(raw), kind)
        far = latent_regret(lat, raw, raw + 3.0 * torch.randn_like(raw), kind)
        assert (near > 0).all() and far.mean() > near.mean()


def test_the_latent_form_replaces_the_reward_regret_in_the_intrinsic_reward():
    out = {}
    for form in ("reward", "latent"):
        model = model_for(**{"behaviour.regret_form": form})
        traj = trajectory(model.wm.ssm, rep_good=[True, True], pref_good=[True, True])
        traj["pprior"] = torch.randn_like(traj["pprior"])  # preference prior away from prior
        parts = model.ac.trajectory_rewards(traj, model.wm)
        out[form] = parts
    reward_form = out["reward"]
    torch.testing.assert_close(reward_form["regret"], torch.zeros(N, H))  # r^p == r^o here
    latent = out["latent"]
    assert (latent["regret"] > 0).all()
    torch.testing.assert_close(latent["reward"], latent["reward_rep"] - latent["regret"] +
                               3e-4 * latent["state_entropy"])


def test_regret_norm_scales_the_regret_to_r_o_std_and_is_off_by_default():
    assert not load_config("cpu").behaviour.regret_norm
    assert not hasattr(model_for().ac, "regret_scale")
    scale = RegretScale()
    regret, reward = 10.0 * torch.randn(64, 15), 0.3 * torch.randn(64, 15)
    scaled = scale(regret, reward)
    torch.testing.assert_close(scaled.std(), reward.std(), rtol=1e-4, atol=1e-5)
    assert int(scale.count) == 1
    model = model_for(**{"behaviour.regret_norm": True})
    traj = trajectory(model.wm.ssm, rep_good=[True, False], pref_good=[False, True])
    parts = model.ac.trajectory_rewards(traj, model.wm)
    raw = parts["reward_pref"] - parts["reward_rep"]
    torch.testing.assert_close(parts["regret"].std(), parts["reward_rep"].std())
    assert not torch.allclose(parts["regret"], raw)


def test_obs_pref_policy_reads_the_observation_and_the_preference_state():
    config = load_config("tiny", overrides={"heads.policy_input": "obs_pref"})
    spec = PointMassEnv().spec
    wm = Agent(config, spec, seed=0).model.wm
    obs_only = Agent(load_config("tiny", overrides={"heads.policy_input": "obs"}), spec,
                     seed=0).model.wm
    assert wm.policy_size == obs_only.policy_size + wm.ssm.latent.feature_size
    state = wm.ssm.initial(3, "cpu")
    obs = {k: torch.randn(3, size) for k, size in zip(wm.decoder.vec_keys, wm.decoder.vec_sizes)}
    state["pstoch"] = torch.rand(3, wm.ssm.latent.feature_size)
    feat = wm.policy_features(state, obs)
    assert feat.shape == (3, wm.policy_size)
    other = dict(state, pstoch=torch.rand(3, wm.ssm.latent.feature_size))
    assert not torch.equal(wm.policy_features(other, obs), feat)  # s^p reaches the policy
    deter = dict(state, deter=torch.randn_like(state["deter"]))
    torch.testing.assert_close(wm.policy_features(deter, obs), feat)  # h does not
    torch.testing.assert_close(obs_only.policy_features(other, obs),
                               obs_only.policy_features(state, obs))  # obs alone ignores s^p
    with pytest.raises(ValueError, match="no preference branch"):
        load_config("tiny", "dreamer_bc", overrides={"heads.policy_input": "obs_pref"})


@pytest.mark.parametrize("overrides", [{"behaviour.regret_form": "latent"},
                                       {"behaviour.regret_norm": True},
                                       {"heads.policy_input": "obs_pref"},
                                       {"ssm.preference_core": "separate",
                                        "heads.policy_input": "obs_pref"}])
def test_each_form_trains_an_update_with_finite_metrics(overrides):
    agent = Agent(load_config("tiny", overrides=overrides), SPEC, seed=0)
    metrics = agent.train(random_batch(SPEC, 4, 16), random_batch(SPEC, 4, 16, seed=1))
    assert agent.step == 1 and metrics["skipped"] == 0.0
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert "imag/regret" in metrics and "imag/regret_std" in metrics
