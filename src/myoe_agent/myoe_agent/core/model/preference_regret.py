"""The preference-regret intrinsic reward (paper eq. 9 and the lemma of section 3.3).

  R_tau = c_r r^o_tau - c_g (r^p_tau - r^o_tau) + alpha H[p(s^o_tau | s^o_{tau-1}, a_{tau-1},
  h_{tau-1})]

r^o and r^p are the shared reward head's predictions on the imagined representation and
preference states. Paper: c_r = c_g = 1, alpha ~ 3e-4; reference: c_r = 1, c_g = 0.5.
Where preferences are good (r^p > r^o), deviating from them lowers R; where the preference
trajectory earns less than the agent (r^p < r^o), the regret term turns positive.

The regret term's forms (behaviour.regret_form, behaviour.regret_norm):
- "reward" (the paper's eq. 9): r^p - r^o.
- "latent" (ours, beyond the paper): D(p(s^p_tau), p(s^o_tau)), the distance between the
  imagined preference and representation priors' parameters, with eq. 4f's D (shifted to be 0
  where they agree). F_dist (eq. 4f) pulls the preference posterior toward the real states of
  successful steps, so this is how far the imagined state strays from where the preference
  says a successful trajectory would be; it depends on the imagined actions through s^o even
  where the preference prior does not (preference_core "separate").
- regret_norm (ours): the term divided by its running std and multiplied by r^o's, so its
  weight against r^o does not depend on the reward head's scale or the distance's units.
"""

from __future__ import annotations

import torch
from torch import nn

from myoe_agent.core.model.distributions import LatentSpace
from myoe_agent.core.model.world_model_loss import distance

Tensor = torch.Tensor


def preference_regret(reward_rep: Tensor, reward_pref: Tensor) -> Tensor:
    """r^p - r^o: how much more the preferred trajectory earns than the agent's."""
    return reward_pref - reward_rep


def latent_regret(latent: LatentSpace, prior: Tensor, pprior: Tensor, kind: str) -> Tensor:
    """D(p(s^p), p(s^o)) per imagined step (regret_form "latent"), on the raw prior parameters
    [..., raw] of the representation (`prior`) and preference (`pprior`) states; >= 0, and 0
    where the two distributions coincide (negative cosine is shifted by 1)."""
    p = latent.dist(pprior).params().float()
    o = latent.dist(prior).params().float()
    return distance(p, o, kind) + (1.0 if kind == "neg_cosine" else 0.0)


class RegretScale(nn.Module):
    """regret_norm: running stds (EMA) of the regret term and of r^o; `__call__` scales the
    regret to r^o's std (r^o's floored at 0.01, the regret's at 1e-6)."""

    def __init__(self, decay: float = 0.99) -> None:
        super().__init__()
        self.decay = decay
        self.register_buffer("regret_std", torch.ones(()))
        self.register_buffer("reward_std", torch.ones(()))
        self.register_buffer("count", torch.zeros((), dtype=torch.long))

    @torch.no_grad()
    def forward(self, regret: Tensor, reward_rep: Tensor) -> Tensor:
        regret_std, reward_std = regret.float().std(), reward_rep.float().std()
        if torch.isfinite(regret_std) and torch.isfinite(reward_std):
            decay = self.decay if self.count > 0 else 0.0
            self.regret_std.mul_(decay).add_((1 - decay) * regret_std)
            self.reward_std.mul_(decay).add_((1 - decay) * reward_std)
            self.count += 1
        return regret * (self.reward_std.clamp(min=0.01) / self.regret_std.clamp(min=1e-6))


def intrinsic_reward(reward_rep: Tensor, reward_pref: Tensor | None, state_entropy: Tensor,
                     reward_scale: float = 1.0, regret_scale: float = 1.0,
                     entropy_scale: float = 3e-4, regret: Tensor | None = None) -> Tensor:
    """R = reward_scale r^o - regret_scale (r^p - r^o) + entropy_scale H (eq. 9); `regret`, when
    given, replaces r^p - r^o (another regret form); without a preference branch (reward_pref
    and regret None, the Drm-BC baseline) or with regret_scale 0 (myoe_noregret) the regret
    term is absent."""
    reward = reward_scale * reward_rep + entropy_scale * state_entropy
    if regret is None and reward_pref is not None:
        regret = preference_regret(reward_rep, reward_pref)
    if regret is not None and regret_scale:
        reward = reward - regret_scale * regret
    return reward
