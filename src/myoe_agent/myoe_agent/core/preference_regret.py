"""The preference-regret intrinsic reward (paper eq. 9 and the lemma of section 3.3).

  R_tau = c_r r^o_tau - c_g (r^p_tau - r^o_tau) + alpha H[p(s^o_tau | s^o_{tau-1}, a_{tau-1},
  h_{tau-1})]

r^o and r^p are the shared reward head's predictions on the imagined representation and
preference states. Paper: c_r = c_g = 1, alpha ~ 3e-4; reference: c_r = 1, c_g = 0.5.
Where preferences are good (r^p > r^o), deviating from them lowers R; where the preference
trajectory earns less than the agent (r^p < r^o), the regret term turns positive.
"""

from __future__ import annotations

import torch

Tensor = torch.Tensor


def preference_regret(reward_rep: Tensor, reward_pref: Tensor) -> Tensor:
    """r^p - r^o: how much more the preferred trajectory earns than the agent's."""
    return reward_pref - reward_rep


def intrinsic_reward(reward_rep: Tensor, reward_pref: Tensor | None, state_entropy: Tensor,
                     reward_scale: float = 1.0, regret_scale: float = 1.0,
                     entropy_scale: float = 3e-4) -> Tensor:
    """R = reward_scale r^o - regret_scale (r^p - r^o) + entropy_scale H (eq. 9); without a
    preference branch (reward_pref None, the Drm-BC baseline) the regret term is absent."""
    reward = reward_scale * reward_rep + entropy_scale * state_entropy
    if reward_pref is not None and regret_scale:
        reward = reward - regret_scale * preference_regret(reward_rep, reward_pref)
    return reward
