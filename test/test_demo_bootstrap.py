"""The demo bootstrap (beyond the paper: pretraining on the demos, demo sequences in every main
batch) and the options that let a small latent agent clone: each would fail if it were off."""

import tempfile

import numpy as np
import pytest
import torch

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.loops.in_process import in_process_replay, insert_episode
from myoe_agent.core.loops.local_runner import expert_episode
from myoe_agent.core.model.distributions import BoundedNormal, symlog
from myoe_agent.core.runtime.agent import Agent
from myoe_agent.core.runtime.demo_mix import demo_rows, mix_demos
from myoe_lab.synthetic import random_batch
from myoe_lab.train_online import train_online
from myoe_robot_interface.spec import RobotSpec
from myoe_sim_bridge.envs.point_mass import PointMassEnv, PointMassExpert

SPEC = RobotSpec(robot="test", task="t", state_dim=5, action_dim=3,
                 action_low=(-2.0, 0.0, -1.0), action_high=(2.0, 1.0, 1.0), goal_dim=2)


class DemoTable:
    """Expert episodes in a replay service of this process (as train_online keeps them);
    `sample(B, T)` is a batch of the replay's "expert" table."""

    def __init__(self, env, seed: int, count: int) -> None:
        self._directory = tempfile.TemporaryDirectory(prefix="myoe-demos-")
        self.replay = in_process_replay(env.spec, self._directory.name, seed)
        for i in range(count):
            insert_episode(self.replay, expert_episode(env, PointMassExpert(), seed + i).columns,
                           "demos", i, True)

    def sample(self, batch_size: int, length: int) -> dict:
        return self.replay.sample("expert", batch_size, length).sequences.columns


def demo_table(env, seed=0, count=3) -> DemoTable:
    return DemoTable(env, seed, count)


def demo_action_error(agent: Agent, env, episodes: int = 3) -> float:
    """Mean squared distance of the eval policy's action from the expert's, acting along the
    expert's own episodes (the acting path: posterior after each observation, then the mode)."""
    errors = []
    for i in range(episodes):
        episode = expert_episode(env, PointMassExpert(), 100 + i).columns
        state = None
        for t in range(len(episode["reward"]) - 1):
            obs = {k: episode[k][t][None] for k in agent.model.obs_keys}
            obs["is_first"] = np.array([t == 0])
            action, state = agent.act(obs, state, "eval")
            errors.append(float(((action[0] - episode["action"][t]) ** 2).sum()))
    return float(np.mean(errors))


def test_demo_rows_and_mixing():
    assert demo_rows(16, 0.0) == 0
    assert demo_rows(16, 0.25) == 4
    assert demo_rows(16, 0.01) == 1  # a positive fraction always gives one sequence
    assert demo_rows(2, 0.9) == 1  # never the whole batch
    batch = random_batch(SPEC, 8, 5, expert_fraction=0.0)
    demos = random_batch(SPEC, 2, 5, seed=1, expert_fraction=1.0)
    mixed = mix_demos(batch, demos)
    assert mixed["is_expert"][:2].all() and not mixed["is_expert"][2:].any()
    np.testing.assert_array_equal(mixed["state"][:2], demos["state"])
    np.testing.assert_array_equal(mixed["state"][2:], batch["state"][2:])
    assert not batch["is_expert"].any(), "the main batch itself must not change"
    with pytest.raises(ValueError, match="lacks column"):
        mix_demos(batch, {k: v for k, v in demos.items() if k != "rho"})
    with pytest.raises(ValueError, match="fewer sequences"):
        mix_demos(batch, random_batch(SPEC, 8, 5))


@pytest.mark.parametrize("agent_name, overrides", [
    ("myoe", {"heads.policy_input": "latent_obs", "behaviour.expert_sample": False}),
    ("mbc", {})])
def test_pretraining_raises_the_policys_fit_to_the_demo_actions(agent_name, overrides):
    env = PointMassEnv(seed=3)
    agent = Agent(load_config("tiny", agent_name, overrides), env.spec, seed=0)
    demos = demo_table(env)
    before = demo_action_error(agent, env)
    for _ in range(60):
        agent.pretrain(demos.sample(agent.batch_size, agent.sequence_length))
    after = demo_action_error(agent, env)
    assert agent.step == 60
    assert after < 0.5 * before, (before, after)


def test_obs_policy_pretraining_fits_the_demo_actions():
    """The observation-only policy on the demos it trains on (on fresh point-mass episodes it
    generalises worse than latent_obs from 3 demos: 0.32 -> 0.16 after 50 updates, then up)."""
    env = PointMassEnv(seed=3)
    agent = Agent(load_config("tiny", "myoe", {"heads.policy_input": "obs"}), env.spec, seed=0)
    demos = demo_table(env)
    probe = agent.batch_tensors(demos.sample(agent.batch_size, agent.sequence_length))

    def expert_loss() -> float:
        with torch.no_grad():
            return float(agent.model.losses(probe, torch.Generator().manual_seed(0),
                                            pretrain=True)[0]["expert"])

    before = expert_loss()
    for _ in range(60):
        agent.pretrain(demos.sample(agent.batch_size, agent.sequence_length))
    assert expert_loss() < 0.3 * before, before


def test_myoe_pretraining_trains_the_world_model_and_policy_but_not_the_critic():
    agent = Agent(load_config("tiny", "myoe"), SPEC, seed=0)
    before = {k: v.clone() for k, v in agent.model.state_dict().items()}
    metrics = agent.pretrain(random_batch(SPEC, 4, 16, expert_fraction=1.0))
    after = agent.model.state_dict()
    changed = {k.split(".")[0] + "." + k.split(".")[1] for k in after
               if not torch.equal(after[k], before[k])}
    assert {"wm.encoder", "wm.ssm", "wm.decoder", "ac.policy"} <= changed, changed
    assert not any(k.startswith("ac.value") for k in changed), changed
    assert metrics["loss/policy"] == 0.0 and metrics["loss/value"] == 0.0
    assert "imag/return" not in metrics  # no imagination


def test_expert_term_averages_over_its_mask_or_the_whole_batch():
    batch = random_batch(SPEC, 8, 16, expert_fraction=0.3, seed=4)
    losses = {}
    for norm in ("batch", "mask"):
        agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_norm": norm,
                                                   "behaviour.expert_sample": False}),
                      SPEC, seed=0)
        tensors = agent.batch_tensors(batch)
        generator = torch.Generator().manual_seed(0)
        out, metrics = agent.model.losses(tensors, generator)
        losses[norm] = float(out["expert"].detach())
        fraction = float(metrics["expert_fraction"])
    assert 0.0 < fraction < 1.0
    assert losses["mask"] == pytest.approx(losses["batch"] / fraction, rel=1e-4)


def test_expert_term_as_the_demo_actions_negative_log_likelihood():
    batch = random_batch(SPEC, 8, 16, expert_fraction=0.3, seed=4)
    out = {}
    for kind in ("mse", "nll"):
        agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_loss": kind,
                                                   "behaviour.expert_norm": "mask"}), SPEC,
                      seed=0)
        tensors = agent.batch_tensors(batch)
        losses, _ = agent.model.losses(tensors, torch.Generator().manual_seed(0))
        out[kind] = float(losses["expert"].detach())
    model = agent.model  # the "nll" one: recompute -log pi(a* | s) over the masked rows
    with torch.no_grad():
        _, _, seq = model.wm.loss(tensors, model.wm.ssm.initial(8, "cpu"),
                                  torch.Generator().manual_seed(0))
        dist = model.ac.dist(model.wm.policy_features(seq, tensors))
        mask = model._expert_mask(tensors)
        nll = -(dist.log_prob(tensors["action"]) * mask).sum() / mask.sum()
    assert out["nll"] == pytest.approx(float(nll), rel=1e-4)
    assert out["nll"] != pytest.approx(out["mse"], rel=1e-2)


def policy_std(agent: Agent, batch: dict) -> float:
    """The policy's mean std on the rows of a batch (posterior features, as the expert term)."""
    with torch.no_grad():
        wm = agent.model.wm
        _, _, seq = wm.loss(batch, wm.ssm.initial(agent.batch_size, "cpu"),
                            torch.Generator().manual_seed(0))
        return float(agent.model.ac.dist(wm.policy_features(seq, batch)).std.mean())


def test_mse_std_fits_the_policy_std_that_mse_leaves_at_its_start():
    env = PointMassEnv(seed=3)
    demos = demo_table(env)
    stds = {}
    for kind in ("mse", "mse_std"):
        agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_loss": kind}), env.spec,
                      seed=0)
        probe = agent.batch_tensors(demos.sample(agent.batch_size, agent.sequence_length))
        before = policy_std(agent, probe)
        for _ in range(40):
            agent.pretrain(demos.sample(agent.batch_size, agent.sequence_length))
        stds[kind] = (before, policy_std(agent, probe))
    assert stds["mse"][1] == pytest.approx(stds["mse"][0], abs=0.02), stds  # untrained
    assert stds["mse_std"][1] < stds["mse_std"][0] - 0.05, stds  # 0.87 -> 0.77 measured


def test_latent_obs_policy_reads_the_observation_and_imagines_with_its_reconstruction():
    agent = Agent(load_config("tiny", "myoe", {"heads.policy_input": "latent_obs"}), SPEC)
    wm = agent.model.wm
    state = wm.ssm.initial(2, "cpu")
    obs = {"state": torch.randn(2, 5), "goal": torch.randn(2, 2)}
    feat = wm.policy_features(state, obs)
    assert feat.shape == (2, wm.ssm.policy_size + 7) == (2, wm.policy_size)
    torch.testing.assert_close(feat[:, -7:], symlog(torch.cat([obs["state"], obs["goal"]], -1)))
    imagined = wm.policy_features(state)  # no observation: the decoder's reconstruction
    torch.testing.assert_close(imagined[:, -7:], wm.decoder.mlp(wm.ssm.rep_features(state)))
    # the observation changes the action at a fixed latent state
    a = agent.model.ac.dist(feat).mode()
    obs2 = {k: v + 1.0 for k, v in obs.items()}
    b = agent.model.ac.dist(wm.policy_features(state, obs2)).mode()
    assert not torch.allclose(a, b)
    paper = Agent(load_config("tiny", "myoe", recipe="paper"), SPEC).model.wm
    assert paper.policy_size == paper.ssm.policy_size


def test_obs_policy_reads_the_observation_alone():
    agent = Agent(load_config("tiny", "myoe", {"heads.policy_input": "obs"}), SPEC)
    wm = agent.model.wm
    obs = {"state": torch.randn(2, 5), "goal": torch.randn(2, 2)}
    state = wm.ssm.initial(2, "cpu")
    assert wm.policy_size == 7
    torch.testing.assert_close(wm.policy_features(state, obs),
                               symlog(torch.cat([obs["state"], obs["goal"]], -1)))
    torch.testing.assert_close(wm.policy_features(state),
                               wm.decoder.mlp(wm.ssm.rep_features(state)))
    # a different recurrent state with the same observation: the same action
    other = {k: v + 1.0 for k, v in state.items()}
    a = agent.model.ac.dist(wm.policy_features(state, obs)).mode()
    b = agent.model.ac.dist(wm.policy_features(other, obs)).mode()
    torch.testing.assert_close(a, b)


def test_train_online_pretrains_on_demos_and_mixes_them_into_main_batches():
    env = PointMassEnv(seed=5)
    config = load_config("tiny", "myoe", {"runtime.pretrain_updates": 3,
                                          "runtime.demo_fraction": 0.25,
                                          "runtime.train_ratio": 64.0})
    agent = Agent(config, env.spec, seed=0)
    seen = {"pretrain": [], "train": []}
    real_pretrain, real_train = agent.pretrain, agent.train

    def pretrain(batch):
        seen["pretrain"].append(bool(batch["is_expert"].all()))
        return real_pretrain(batch)

    def train(batch, positive=None):
        seen["train"].append(bool(batch["is_expert"][:2].all()))
        return real_train(batch, positive)

    agent.pretrain, agent.train = pretrain, train
    result = train_online(agent, env, PointMassExpert(), env_steps=100, demos=2,
                          progress=False)
    assert seen["pretrain"] == [True] * 3, "pretraining sees demo-only batches"
    assert seen["train"] and all(seen["train"]), "the first 2 of 8 sequences are the demos'"
    assert result.updates == 3 + len(seen["train"])


def test_the_policy_term_ramps_in_after_pretraining():
    config = load_config("tiny", "myoe", {"runtime.pretrain_updates": 2,
                                          "runtime.policy_warmup": 4})
    agent = Agent(config, SPEC, seed=0)
    demos = random_batch(SPEC, 4, 8, expert_fraction=1.0)
    ramps = [agent.pretrain(demos)["policy_ramp"] for _ in range(2)]
    ramps += [agent.train(random_batch(SPEC, 4, 8, seed=i))["policy_ramp"] for i in range(5)]
    assert ramps == [0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0]
    # at ramp 0 the policy term moves nothing: a pure RL loss leaves the policy as it was
    fresh = Agent(load_config("tiny", "myoe", {"runtime.pretrain_updates": 5,
                                               "runtime.policy_warmup": 10,
                                               "behaviour.expert_scale": 0.0}), SPEC, seed=0)
    before = {k: v.clone() for k, v in fresh.model.state_dict().items() if "ac.policy" in k}
    fresh.train(random_batch(SPEC, 4, 8, seed=9))
    after = fresh.model.state_dict()
    assert all(torch.equal(after[k], v) for k, v in before.items())
    assert Agent(load_config("tiny", "myoe", {"runtime.policy_warmup": 0}), SPEC).policy_ramp() \
        == 1.0


def test_positive_mask_also_clones_the_agents_own_successful_steps():
    """behaviour.expert_mask "positive": eq. 13c's mask covers the steps with rho > 0 of the
    agent's own episodes beside the expert ones (as MBC clones them); "expert" (the paper's)
    only the expert steps."""
    batch = random_batch(SPEC, 8, 16, expert_fraction=0.3, seed=5)
    fractions, losses = {}, {}
    for mask in ("expert", "positive"):
        agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_mask": mask,
                                                   "behaviour.expert_norm": "batch"}),
                      SPEC, seed=0)
        tensors = agent.batch_tensors(batch)
        out, metrics = agent.model.losses(tensors, torch.Generator().manual_seed(0))
        fractions[mask], losses[mask] = float(metrics["expert_fraction"]), float(out["expert"])
    rows = ~batch["is_last"]
    expert = (batch["is_expert"] & rows).mean()
    positive = ((batch["is_expert"] | (batch["rho"] > 0)) & rows).mean()
    assert 0.0 < expert < positive < 1.0
    assert fractions["expert"] == pytest.approx(expert)
    assert fractions["positive"] == pytest.approx(positive)
    assert losses["positive"] > losses["expert"]  # more rows summed over the same count


def test_clipped_mean_is_the_mean_of_the_clipped_samples():
    raw = torch.tensor([[0.0, 0.0], [3.0, -1.0], [-0.5, 2.0], [1.2, -4.0]])  # tanh mean, std
    dist = BoundedNormal(raw)
    samples = dist.mean + dist.std * torch.randn((200_000,) + raw.shape[:1] + (1,),
                                                 generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(dist.clipped_mean(), samples.clamp(-1, 1).mean(0),
                               atol=4e-3, rtol=0.0)


@pytest.mark.parametrize("clip", [False, True])
def test_expert_clip_keeps_the_mean_that_cloning_its_own_clipped_actions_shrinks(clip):
    """behaviour.expert_clip: the mean fitted to the agent's own emitted (clipped) actions, as
    the positive mask clones them, is the mean they came from; without it, a smaller one."""
    agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_clip": clip},
                              recipe="bootstrap"), SPEC, seed=0)
    assert not agent.config.behaviour.expert_sample  # the bootstrap recipe's mean
    ac, rng = agent.model.ac, torch.Generator().manual_seed(1)
    feat = torch.randn(64, agent.model.wm.policy_size, generator=rng)
    optim = torch.optim.Adam(ac.policy.parameters(), lr=3e-3)
    true_mean = 0.7
    for _ in range(400):
        with torch.no_grad():  # the agent's own actions: N(0.7, its std), clipped on emission
            std = ac.dist(feat).std
            emitted = (true_mean + std * torch.randn(std.shape, generator=rng)).clamp(-1, 1)
        loss = ac.expert_loss(feat, emitted, torch.ones(64), rng, own=torch.ones(64)).mean()
        optim.zero_grad()
        loss.backward()
        optim.step()
    with torch.no_grad():
        dist = ac.dist(feat)
        fitted, std = float(dist.mode().mean()), float(dist.std.mean())
    assert std > 0.5, std  # wide, as exploration starts: where the clipping matters
    if clip:
        assert fitted == pytest.approx(true_mean, abs=0.05), fitted
    else:
        assert fitted < true_mean - 0.1, fitted  # E[clip(a)]: 0.49 at std 0.89


def test_expert_clip_changes_the_own_rows_and_leaves_the_demo_rows_as_they_were():
    batch = random_batch(SPEC, 8, 16, expert_fraction=0.3, seed=4)  # own rows: rho > 0
    demos_only = dict(batch, rho=np.where(np.asarray(batch["is_expert"]), 1.0, 0.0))
    out = {}
    for clip in (False, True):
        agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_clip": clip,
                                                   "behaviour.expert_mask": "positive"},
                                  recipe="bootstrap"), SPEC, seed=0)
        for name, rows in (("own", batch), ("demos", demos_only)):
            losses, _ = agent.model.losses(agent.batch_tensors(rows),
                                           torch.Generator().manual_seed(0))
            out[name, clip] = float(losses["expert"].detach())
    assert out["demos", True] == pytest.approx(out["demos", False], rel=1e-6)
    assert out["own", True] != pytest.approx(out["own", False], rel=1e-3)


def test_expert_clip_is_refused_where_it_has_no_meaning():
    with pytest.raises(ValueError, match="expert_clip"):
        load_config("tiny", "myoe", {"behaviour.expert_clip": True,
                                     "behaviour.expert_loss": "nll"}, recipe="bootstrap")


@pytest.mark.parametrize("drawn", [False, True])
def test_expert_drawn_fits_the_own_rows_to_the_actions_as_drawn(drawn):
    """behaviour.expert_drawn: on the agent's own rows the expert term's target is the action
    as the policy drew it (episodes keep it so; beyond the robot's bounds where the sample
    fell there), on the demo rows the action as stored; without it, the action clipped."""
    batch = random_batch(SPEC, 8, 16, expert_fraction=0.3, seed=4)
    own = ~np.asarray(batch["is_expert"])
    low, high = np.asarray(SPEC.action_low), np.asarray(SPEC.action_high)
    beyond = np.where(own[..., None], high + 0.5 * (high - low), batch["action"])  # 1.5 x range
    at_bound = np.where(own[..., None], high, batch["action"])
    agent = Agent(load_config("tiny", "myoe", {"behaviour.expert_drawn": drawn,
                                               "behaviour.expert_mask": "positive"}),
                  SPEC, seed=0)
    out = {}
    for name, action in (("beyond", beyond), ("at_bound", at_bound)):
        rows = dict(batch, action=action.astype(np.float32), rho=np.ones_like(batch["rho"]))
        tensors = agent.batch_tensors(rows)
        assert float(tensors["action"].max()) == 1.0  # every model sees the clipped action
        losses, _ = agent.model.losses(tensors, torch.Generator().manual_seed(0))
        out[name] = float(losses["expert"].detach())
    if drawn:  # own targets 2.0 (normalised) against a tanh mean below 1: a larger miss
        assert out["beyond"] > out["at_bound"] + 0.5, out
    else:
        assert out["beyond"] == pytest.approx(out["at_bound"], rel=1e-6)


def test_expert_drawn_is_refused_beside_expert_clip():
    with pytest.raises(ValueError, match="expert_drawn"):
        load_config("tiny", "myoe", {"behaviour.expert_clip": True,
                                     "behaviour.expert_drawn": True}, recipe="bootstrap")
    # the default recipe has expert_drawn on: the refusal says how to take the clip instead
    with pytest.raises(ValueError, match="behaviour.expert_drawn: false"):
        load_config("tiny", "myoe", {"behaviour.expert_clip": True})
    assert load_config("tiny", "myoe", {"behaviour.expert_clip": True,
                                        "behaviour.expert_drawn": False}).behaviour.expert_clip
