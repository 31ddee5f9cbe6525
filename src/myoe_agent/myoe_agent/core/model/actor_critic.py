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

from myoe_agent.core.conf.config import BehaviourConfig, HeadsConfig
from myoe_agent.core.model.distributions import BoundedNormal
from myoe_agent.core.model.networks import MLP
from myoe_agent.core.model.preference_regret import (
    RegretScale,
    intrinsic_reward,
    latent_regret,
    preference_regret,
)
from myoe_agent.core.model.returns import gae, replay_returns
from myoe_agent.core.model.scalar_heads import value_head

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
        self.value = value_head(value_size, heads)  # heads.value_loss: mse or twohot
        self.slow_value = copy.deepcopy(self.value).requires_grad_(False)
        self.retnorm = ReturnNormalizer()
        if cfg.regret_norm:
            self.regret_scale = RegretScale()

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
        regret = None
        if ssm.preference:  # one call of the shared reward head for r^o and r^p
            both = wm.reward_value(torch.cat([rep, ssm.pref_features(traj)[:, 1:]], 0))
            out["reward_rep"], out["reward_pref"] = both.chunk(2, 0)
            if cfg.regret_form == "latent":
                regret = latent_regret(ssm.latent, traj["prior"], traj["pprior"],
                                       wm.cfg.wm_loss.distance)
            else:  # eq. 9
                regret = preference_regret(out["reward_rep"], out["reward_pref"])
            if cfg.regret_norm:
                regret = self.regret_scale(regret, out["reward_rep"])
            out["regret"] = regret
        else:
            out["reward_rep"] = wm.reward_value(rep)
        out["reward"] = intrinsic_reward(out["reward_rep"], None, out["state_entropy"],
                                         cfg.reward_scale, cfg.regret_scale,
                                         cfg.state_entropy_scale, regret=regret)
        return out

    def critic(self, feat: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """The value head's raw output, its prediction V and the target network's V' (no
        gradient) on features [..., F]."""
        out = self.value(feat)
        with torch.no_grad():
            slow = self.slow_value.mean(self.slow_value(feat))
        return out, self.value.mean(out), slow

    def value_loss(self, out: Tensor, ret: Tensor, slow: Tensor) -> Tensor:
        """Eq. 12: the critic's loss to sg(G) plus alpha times its loss to sg(V'), per state;
        with the "mse" head 0.5 ||V - sg(G)||^2 + alpha 0.5 ||V - sg(V')||^2."""
        return self.value.loss(out, ret.detach()) + self.cfg.slow_value_reg * self.value.loss(
            out, slow.detach())

    def imagination_losses(self, traj: dict[str, Tensor], wm,
                           start_cont: Tensor) -> tuple[dict, dict, Tensor]:
        """Policy and value losses [N, H] on an imagined trajectory (see imagination.py), and
        the lambda-returns G_0 [N] of its start states (the replay value loss's bootstrap)."""
        cfg, ssm = self.cfg, wm.ssm
        parts = self.trajectory_rewards(traj, wm)
        rep = ssm.rep_features(traj)
        with torch.no_grad():
            discount = cfg.discount * parts["cont"]
            alive = torch.cat([start_cont.unsqueeze(1), parts["cont"][:, :-1]], 1).cumprod(1)
        out, value, slow = self.critic(rep)
        target = slow if cfg.slow_target else value.detach()
        advantage, ret = gae(parts["reward"], target, discount, cfg.lam)  # eq. 10-11
        scale = self.retnorm.observe(ret) if cfg.return_norm else torch.ones(())
        advantage = advantage / scale
        dist = self.dist(wm.policy_features(traj)[:, :-1])
        logp = dist.log_prob(traj["action"][:, :-1])
        ent = dist.entropy()
        losses = {
            "policy": -alive * (logp * advantage.detach() + cfg.actor_entropy * ent),  # eq. 13
            "value": alive * self.value_loss(out[:, :-1], ret, slow[:, :-1]),  # eq. 12
        }
        metrics = {"imag/reward": parts["reward"].mean(),
                   "imag/reward_rep": parts["reward_rep"].mean(), "imag/return": ret.mean(),
                   "imag/value": value.mean(), "imag/advantage": advantage.mean(),
                   "imag/advantage_std": advantage.std(), "imag/policy_entropy": ent.mean(),
                   "imag/alive": alive.mean(), "imag/return_scale": scale}
        if "reward_pref" in parts:
            metrics["imag/reward_pref"] = parts["reward_pref"].mean()
            metrics["imag/regret"] = parts["regret"].mean()  # the form in use, as scaled
            metrics["imag/regret_std"] = parts["regret"].std()
            metrics["imag/reward_pref_std"] = parts["reward_pref"].std()
        return losses, metrics, ret[:, 0].detach()

    def replay_value_loss(self, feat: Tensor, batch: dict[str, Tensor], start_return: Tensor,
                          start_index: Tensor) -> tuple[Tensor, dict]:
        """The reference's replay value loss ("repval"; the paper has none): eq. 12 on the
        replayed posterior states s_t of a batch [B, T], toward lambda-returns of the real
        rewards along the sequence (eq. 11, lambda cut at episode ends) that bootstrap with the
        imagination's G_0 [N] from the states it started from (flat indices `start_index` into
        B*T; reference: every state), and with the target value elsewhere (the imagination
        starts from behaviour.imag_starts states only). Features are fixed inputs unless
        behaviour.repval_grad_to_model. Returns the mean over real rows and metrics."""
        cfg = self.cfg
        feat = feat if cfg.repval_grad_to_model else feat.detach()
        out, value, slow = self.critic(feat)
        valid = batch["valid"]
        with torch.no_grad():
            boot = (slow if cfg.slow_target else value).detach().flatten()
            boot = boot.index_copy(0, start_index, start_return.float()).view_as(value)
            ret, weight = replay_returns(batch["reward"], boot, batch["is_last"],
                                         batch["is_terminal"], valid, cfg.discount, cfg.lam)
        per_state = weight * self.value_loss(out[:, :-1], ret, slow[:, :-1])  # eq. 12
        loss = per_state.sum() / valid[:, :-1].sum().clamp(min=1)
        rows = weight.sum().clamp(min=1.0)
        metrics = {"repval/return": (weight * ret).sum() / rows,
                   "repval/value": (weight * value[:, :-1].detach()).sum() / rows}
        return loss, metrics

    def expert_loss(self, feat: Tensor, action: Tensor, mask: Tensor,
                    generator: torch.Generator | None, own: Tensor | None = None) -> Tensor:
        """beta m_t ||a_t - a*_t||^2 (eq. 13c, as a loss; beta applied by the caller), a_t a
        reparameterised sample of pi (paper) or its mean; or -log pi(a*_t | s_t) ("nll"); or
        "mse_std": the mean's squared error, and the std by the likelihood of a*_t around the
        stopped mean, so that the std, which the mean's error alone never trains, becomes the
        clone's own miss and exploration starts around the clone instead of at the initial
        std (0.89 of the [-1, 1] range). With behaviour.expert_clip, on the `own` rows (the
        agent's own sampled actions, clipped as it emitted them) a_t is the action as the
        agent emits it: the sample clipped, or for the mean E[clip(a)] under the policy with
        its std stopped; a demo's action, emitted without noise, keeps the plain form."""
        dist, kind, target = self.dist(feat), self.cfg.expert_loss, action.float()
        if kind == "nll":
            return mask * -dist.log_prob(target)
        sample = self.cfg.expert_sample and kind == "mse"
        pred = dist.sample(generator) if sample else dist.mode()
        if self.cfg.expert_clip and own is not None:  # the emitted action's error (mse only)
            emitted = pred.clamp(-1.0, 1.0) if sample else dist.clipped_mean(dist.std.detach())
            pred = torch.where(own.bool().unsqueeze(-1), emitted, pred)
        loss = ((pred - target) ** 2).sum(-1)
        if kind == "mse_std":  # the std fitted to the stopped mean's miss
            miss = (target - pred.detach()) / dist.std
            loss = loss + (0.5 * miss ** 2 + torch.log(dist.std)).sum(-1)
        return mask * loss
