"""TD errors and GAE-lambda (paper eq. 10-11) against hand-computed values."""

import pytest
import torch

from myoe_agent.core.model.returns import gae, td_errors

R = torch.tensor([[1.0, 0.0, 2.0]])
V = torch.tensor([[0.5, 1.0, -1.0, 3.0]])
D = torch.tensor([[0.9, 0.9, 0.0]])  # the last transition ends the episode


def test_td_errors_by_hand():
    # delta_k = R_k + d_k V_{k+1} - V_k
    expected = torch.tensor([[1.0 + 0.9 * 1.0 - 0.5, 0.0 + 0.9 * -1.0 - 1.0, 2.0 + 0.0 + 1.0]])
    torch.testing.assert_close(td_errors(R, V, D), expected)


def test_gae_by_hand():
    lam = 0.5
    d0, d1, d2 = 1.4, -1.9, 3.0
    a2 = d2
    a1 = d1 + 0.9 * lam * a2
    a0 = d0 + 0.9 * lam * a1
    adv, ret = gae(R, V, D, lam)
    torch.testing.assert_close(adv, torch.tensor([[a0, a1, a2]]))
    torch.testing.assert_close(ret, adv + V[:, :-1])


def test_lambda_zero_is_one_step_td():
    adv, ret = gae(R, V, D, 0.0)
    torch.testing.assert_close(adv, td_errors(R, V, D))
    torch.testing.assert_close(ret, R + D * V[:, 1:])


def test_lambda_one_is_monte_carlo():
    rewards = torch.tensor([[1.0, 2.0, 3.0, 4.0]])
    values = torch.tensor([[9.0, -3.0, 7.0, 2.0, 10.0]])  # only the last one may matter
    disc = torch.full((1, 4), 0.9)
    _, ret = gae(rewards, values, disc, 1.0)
    expected = [sum(0.9 ** j * rewards[0, k + j] for j in range(4 - k)) + 0.9 ** (4 - k) * 10.0
                for k in range(4)]
    torch.testing.assert_close(ret, torch.tensor([expected]))


def test_batched_leading_dims_and_shape_errors():
    adv, ret = gae(torch.zeros(5, 7, 3), torch.zeros(5, 7, 4), torch.ones(5, 7, 3), 0.95)
    assert adv.shape == ret.shape == (5, 7, 3)
    with pytest.raises(ValueError, match="one more step"):
        gae(torch.zeros(2, 3), torch.zeros(2, 3), torch.ones(2, 3), 0.9)
    with pytest.raises(ValueError, match="lambda"):
        gae(R, V, D, 1.5)
