"""The lemma of paper section 3.3 on a controlled reward head: deviating from good preferences
lowers the intrinsic reward; where preferences earn less than the agent, the regret term is
positive and the agent follows the reward."""

import pytest
import torch
from torch import nn

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.model.preference_regret import intrinsic_reward, preference_regret
from myoe_agent.core.model.returns import gae
from myoe_agent.core.runtime.agent import Agent
from myoe_sim_bridge.envs.point_mass import PointMassEnv

H, N = 4, 2


class ProbeReward(nn.Module):
    """A reward head that reads one feature: r = feat[index] (index in the stoch part)."""

    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = index

    def forward(self, feat):
        return feat[..., self.index:self.index + 1]

    def mean(self, out):  # as the "mse" reward head reads its output
        return out.squeeze(-1).float()


def controlled_model(regret_scale=1.0):
    config = load_config("tiny", overrides={"behaviour.regret_scale": regret_scale})
    model = Agent(config, PointMassEnv().spec, seed=0).model
    ssm = model.wm.ssm
    model.wm.reward = ProbeReward(ssm.cfg.deter)  # the first class of the first categorical
    return model


def trajectory(ssm, rep_good, pref_good):
    """N imagined trajectories; row i's representation / preference states sit in the rewarded
    class (reward 1) or another one (reward 0)."""
    feat, classes = ssm.latent.feature_size, ssm.cfg.classes

    def states(good):
        x = torch.zeros(N, H + 1, feat)
        for i, g in enumerate(good):
            x[i, :, 0 if g else 1] = 1.0  # class 0 of categorical 0 carries the reward
            x[i, :, classes::classes] = 1.0  # the other categoricals: class 0
        return x
    return {"deter": torch.zeros(N, H + 1, ssm.cfg.deter), "stoch": states(rep_good),
            "pstoch": states(pref_good), "prior": torch.zeros(N, H, ssm.latent.raw_size),
            "pprior": torch.zeros(N, H, ssm.latent.raw_size),
            "action": torch.zeros(N, H + 1, 2)}


def test_case1_deviating_from_good_preferences_lowers_the_intrinsic_reward():
    model = controlled_model()
    traj = trajectory(model.wm.ssm, rep_good=[True, False], pref_good=[True, True])
    parts = model.ac.trajectory_rewards(traj, model.wm)
    follow, deviate = parts["reward"][0], parts["reward"][1]
    assert (follow > deviate).all()
    regret = preference_regret(parts["reward_rep"], parts["reward_pref"])
    torch.testing.assert_close(regret[0], torch.zeros(H))  # aligned: regret -> 0
    assert (regret[1] > 0).all()  # deviating: r^p > r^o, penalised
    # eq. 9 with the paper's coefficients: R = r^o - (r^p - r^o) (+ equal entropy terms)
    torch.testing.assert_close(follow - deviate, torch.full((H,), 2.0))


def test_case1_following_preferences_gets_the_higher_return_and_advantage():
    model = controlled_model()
    traj = trajectory(model.wm.ssm, rep_good=[True, False], pref_good=[True, True])
    losses, metrics, _ = model.ac.imagination_losses(traj, model.wm, torch.ones(N))
    assert torch.isfinite(metrics["imag/return"]) and losses["policy"].shape == (N, H)
    parts = model.ac.trajectory_rewards(traj, model.wm)
    values = torch.zeros(N, H + 1)
    adv, ret = gae(parts["reward"], values, 0.99 * parts["cont"], 0.95)
    assert ret[0, 0] > ret[1, 0] and adv[0, 0] > adv[1, 0]


def test_case2_sub_optimal_preferences_make_the_regret_term_positive():
    model = controlled_model()
    traj = trajectory(model.wm.ssm, rep_good=[True, True], pref_good=[False, True])
    parts = model.ac.trajectory_rewards(traj, model.wm)
    regret_term = -preference_regret(parts["reward_rep"], parts["reward_pref"])
    assert (regret_term[0] > 0).all()  # r^p < r^o: -(r^p - r^o) > 0
    assert (parts["reward"][0] > parts["reward"][1]).all()  # beating the preference pays
    assert (parts["reward"][0] > parts["reward_rep"][0]).all()


@pytest.mark.parametrize("scale", [0.0, 0.5, 1.0])
def test_regret_scale_is_configurable(scale):
    r_o, r_p, ent = torch.tensor([0.2]), torch.tensor([1.0]), torch.tensor([2.0])
    expected = r_o - scale * (r_p - r_o) + 3e-4 * ent
    torch.testing.assert_close(intrinsic_reward(r_o, r_p, ent, 1.0, scale, 3e-4), expected)
    torch.testing.assert_close(intrinsic_reward(r_o, None, ent, 1.0, scale, 3e-4),
                               r_o + 3e-4 * ent)
