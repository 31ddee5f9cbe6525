"""Behaviour learning through preference regret (paper eq. 9-13).

Policy pi(a | s^o, s^p, h), value V(s^o, h) and its EMA target V'. On imagined trajectories:
intrinsic reward (eq. 9), TD errors and GAE-lambda (eq. 10-11), the value loss with the target
network term (eq. 12) and the policy loss: advantage, entropy (eq. 13a-b). On replayed states:
the masked expert-action term (eq. 13c, "actor refreshing").
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from myoe_agent.core.config import BehaviourConfig, HeadsConfig
from myoe_agent.core.distributions import BoundedNormal
from myoe_agent.core.networks import MLP
from myoe_agent.core.preference_regret import intrinsic_reward, preference_regret
from myoe_agent.core.returns import gae

Tensor = torch.Tensor


class ReturnNormalizer(nn.Module):
    """DreamerV3's advantage scale: EMA of the 5th..95th percentile range of returns, at
    least 1, so sparse small returns are not blown up (reference: retnorm). `observe` gives the
    scale including this batch; the EMA keeps it only once the update is `commit`ted."""

    def __init__(self, decay: float = 0.99) -> None:
        super().__init__()
        self.decay = decay
        self.register_buffer("low", torch.zeros(()))
        self.register_buffer("high", torch.zeros(()))
        self.register_buffer("count", torch.zeros((), dtype=torch.long))
        self._pending: tuple[Tensor, Tensor] | None = None

    @torch.no_grad()
    def observe(self, returns: Tensor) -> Tensor:
        flat = returns.detach().float().flatten()
        if flat.numel() > 8192:  # quantiles of a strided subset: the same up to noise
            flat = flat[:: flat.numel() // 8192 + 1]
        low, high = torch.quantile(flat, torch.tensor([0.05, 0.95], device=flat.device))
        if torch.isfinite(low) and torch.isfinite(high):
            decay = self.decay if self.count > 0 else 0.0
            low = decay * self.low + (1 - decay) * low
            high = decay * self.high + (1 - decay) * high
            self._pending = (low, high)
            return torch.clamp(high - low, min=1.0)
        return self.scale()

    @torch.no_grad()
    def commit(self, keep: bool = True) -> None:
        if keep and self._pending is not None:
            self.low.copy_(self._pending[0])
            self.high.copy_(self._pending[1])
            self.count += 1
        self._pending = None

    def scale(self) -> Tensor:
        return torch.clamp(self.high - self.low, min=1.0)


class ActorCritic(nn.Module):
    def __init__(self, policy_size: int, value_size: int, action_dim: int, heads: HeadsConfig,
                 cfg: BehaviourConfig) -> None:
        super().__init__()
        self.cfg, self.heads = cfg, heads
        kw = dict(norm=heads.norm, act=heads.act)
        self.policy = MLP(policy_size, heads.units, heads.layers, 2 * action_dim, **kw)
        self.value = MLP(value_size, heads.units, heads.layers, 1, out_scale=0.0, **kw)
        self.slow_value = copy.deepcopy(self.value).requires_grad_(False)
        self.retnorm = ReturnNormalizer()

    def dist(self, feat: Tensor) -> BoundedNormal:
        return self.dist_from_raw(self.policy(feat))

    def dist_from_raw(self, raw: Tensor) -> BoundedNormal:
        return BoundedNormal(raw, self.heads.policy_min_std, self.heads.policy_max_std)

    @torch.no_grad()
    def after_update(self, applied: bool) -> None:
        """V' <- (1 - rate) V' + rate V (the target network, every applied update); keep the
        return statistics of an applied update only."""
        self.retnorm.commit(applied)
        if not applied:
            return
        for slow, fast in zip(self.slow_value.parameters(), self.value.parameters()):
            slow.lerp_(fast.detach(), self.cfg.slow_value_rate)

    @torch.no_grad()
    def trajectory_rewards(self, traj: dict[str, Tensor], wm) -> dict[str, Tensor]:
        """Intrinsic rewards R of the transitions into states 1..H (eq. 9), with their parts
        and the continuation probabilities, all [N, H]."""
        cfg, ssm = self.cfg, wm.ssm
        rep = ssm.rep_features(traj)[:, 1:]
        out = {"state_entropy": ssm.latent.dist(traj["prior"]).entropy(),
               "cont": wm.continue_prob(rep)}
        pref = None
        if ssm.preference:  # one call of the shared reward head for r^o and r^p
            both = wm.reward_value(torch.cat([rep, ssm.pref_features(traj)[:, 1:]], 0))
            out["reward_rep"], pref = both.chunk(2, 0)
            out["reward_pref"] = pref
        else:
            out["reward_rep"] = wm.reward_value(rep)
        out["reward"] = intrinsic_reward(out["reward_rep"], pref, out["state_entropy"],
                                         cfg.reward_scale, cfg.regret_scale,
                                         cfg.state_entropy_scale)
        return out

    def imagination_losses(self, traj: dict[str, Tensor], wm,
                           start_cont: Tensor) -> tuple[dict, dict]:
        """Policy and value losses [N, H] on an imagined trajectory (see imagination.py)."""
        cfg, ssm = self.cfg, wm.ssm
        parts = self.trajectory_rewards(traj, wm)
        rep = ssm.rep_features(traj)
        with torch.no_grad():
            discount = cfg.discount * parts["cont"]
            alive = torch.cat([start_cont.unsqueeze(1), parts["cont"][:, :-1]], 1).cumprod(1)
            slow = self.slow_value(rep).squeeze(-1).float()
        value = self.value(rep).squeeze(-1).float()
        target = slow if cfg.slow_target else value.detach()
        advantage, ret = gae(parts["reward"], target, discount, cfg.lam)  # eq. 10-11
        scale = self.retnorm.observe(ret) if cfg.return_norm else torch.ones(())
        advantage = advantage / scale
        dist = self.dist(wm.policy_features(traj)[:, :-1])
        logp = dist.log_prob(traj["action"][:, :-1])
        ent = dist.entropy()
        losses = {
            "policy": -alive * (logp * advantage.detach() + cfg.actor_entropy * ent),  # eq. 13
            "value": alive * 0.5 * ((value[:, :-1] - ret.detach()) ** 2 + cfg.slow_value_reg
                                    * (value[:, :-1] - slow[:, :-1]) ** 2),  # eq. 12
        }
        metrics = {"imag/reward": parts["reward"].mean(),
                   "imag/reward_rep": parts["reward_rep"].mean(), "imag/return": ret.mean(),
                   "imag/value": value.mean(), "imag/advantage": advantage.mean(),
                   "imag/advantage_std": advantage.std(), "imag/policy_entropy": ent.mean(),
                   "imag/alive": alive.mean(), "imag/return_scale": scale}
        if "reward_pref" in parts:
            metrics["imag/reward_pref"] = parts["reward_pref"].mean()
            metrics["imag/regret"] = preference_regret(parts["reward_rep"],
                                                       parts["reward_pref"]).mean()
        return losses, metrics

    def expert_loss(self, feat: Tensor, action: Tensor, mask: Tensor,
                    generator: torch.Generator | None) -> Tensor:
        """beta m_t ||a_t - a*_t||^2 (eq. 13c, as a loss; beta applied by the caller), a_t a
        reparameterised sample of pi (paper) or its mean; or -log pi(a*_t | s_t) ("nll"); or
        "mse_std": the mean's squared error, and the std by the likelihood of a*_t around the
        stopped mean, so that the std, which the mean's error alone never trains, becomes the
        clone's own miss and exploration starts around the clone instead of at the initial
        std (0.89 of the [-1, 1] range)."""
        dist, kind, target = self.dist(feat), self.cfg.expert_loss, action.float()
        if kind == "nll":
            return mask * -dist.log_prob(target)
        sample = self.cfg.expert_sample and kind == "mse"
        pred = dist.sample(generator) if sample else dist.mode()
        loss = ((pred - target) ** 2).sum(-1)
        if kind == "mse_std":  # the std fitted to the stopped mean's miss
            miss = (target - pred.detach()) / dist.std
            loss = loss + (0.5 * miss ** 2 + torch.log(dist.std)).sum(-1)
        return mask * loss
