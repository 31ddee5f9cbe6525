"""The regret probe (core/model/regret_probe.py): a preference prior driven by the imagined actions
(preference_core "shared", eq. 2's one core) makes r^p and the regret move with the actions; the
separate core's r^p cannot, by construction; the re-roll reproduces the imagination; the policy's
reading of s^p is seen where it reads s^p and nowhere else."""

import pytest
import torch
from test_core_preference_regret import ProbeReward
from torch import nn

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.model.regret_probe import QUANTITIES, probe_batch
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch
from myoe_sim_bridge.envs.point_mass import PointMassEnv

SPEC = PointMassEnv().spec


class LinearReward(nn.Module):
    """A fixed random linear reward head over [h, s]: r^p - r^o = w_s (s^p - s^o), which moves
    with the actions wherever s^o or s^p does (a fresh head's zero-initialised output layer
    would predict 0 everywhere and show nothing)."""

    def __init__(self, size: int) -> None:
        super().__init__()
        self.linear = nn.Linear(size, 1)
        with torch.no_grad():
            self.linear.weight.copy_(torch.randn(1, size, generator=torch.Generator()
                                                 .manual_seed(1)))

    def forward(self, feat):
        return self.linear(feat)

    def mean(self, out):
        return out.squeeze(-1).float()


def probed(agent="myoe", **overrides):
    agent = Agent(load_config("tiny", agent, overrides=overrides), SPEC, seed=0)
    ssm = agent.model.wm.ssm
    agent.model.wm.reward = LinearReward(ssm.cfg.deter + ssm.latent.feature_size)
    batch = agent.batch_tensors(random_batch(SPEC, 4, 16))
    return probe_batch(agent.model, batch, seed=0, perturb=0.3)


def test_a_preference_core_driven_by_the_actions_makes_the_regret_move_with_them():
    figures = probed(**{"ssm.preference_core": "shared"})
    assert figures["reroll_error"] < 1e-5  # the open-loop re-roll is the imagination itself
    for q in QUANTITIES:
        assert figures[f"sensitivity/{q}"] > 1e-4, q
        assert figures[f"std/{q}"] > 0, q


def test_the_separate_core_leaves_r_p_independent_of_the_actions():
    figures = probed(**{"ssm.preference_core": "separate"})
    assert figures["reroll_error"] < 1e-5
    assert figures["sensitivity/reward_pref"] == 0.0  # exactly: no path from a to h^p, s^p
    assert figures["sensitivity/reward_rep"] > 1e-4
    # -(r^p - r^o) = r^o - const: the regret moves exactly as r^o does
    assert figures["sensitivity/regret_reward"] == pytest.approx(
        figures["sensitivity/reward_rep"], rel=1e-4)


def test_the_probe_sees_whether_the_policy_reads_the_preference():
    assert probed(**{"heads.policy_input": "latent"})["policy_pref_sensitivity"] > 1e-4
    assert probed(**{"heads.policy_input": "obs_pref"})["policy_pref_sensitivity"] > 1e-4
    assert probed(**{"heads.policy_input": "obs"})["policy_pref_sensitivity"] == 0.0


def test_an_agent_without_a_preference_branch_has_no_regret_to_probe():
    with pytest.raises(ValueError, match="no preference branch"):
        probed("dreamer_bc")
    with pytest.raises(ValueError, match="perturb must be positive"):
        agent = Agent(load_config("tiny", "myoe"), SPEC, seed=0)
        probe_batch(agent.model, agent.batch_tensors(random_batch(SPEC, 4, 16)), perturb=0.0)


def test_the_advantage_figures_see_a_regret_and_its_absence():
    figures = probed(**{"ssm.preference_core": "shared"})
    assert figures["advantage_change"] > 1e-3 and figures["advantage_corr"] < 1.0
    # noregret: the probe still shows what the regret would change (at scale 1)
    assert probed("myoe_noregret")["advantage_change"] > 1e-3
    # a reward head that reads h alone: with the shared core r^p = r^o exactly, no regret
    agent = Agent(load_config("tiny", "myoe"), SPEC, seed=0)
    agent.model.wm.reward = ProbeReward(0)
    figures = probe_batch(agent.model, agent.batch_tensors(random_batch(SPEC, 4, 16)))
    assert figures["advantage_change"] == 0.0
    assert figures["advantage_corr"] == pytest.approx(1.0)
