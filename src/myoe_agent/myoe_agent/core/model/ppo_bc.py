"""PPO-BC, a model-free baseline of the paper: PPO (Schulman et al. 2017) with GAE-lambda
(Schulman et al. 2016, core/model/returns.py) plus behaviour cloning of the expert's actions.

Networks: a policy pi(a | o) and a value V(o), each an MLP on its own observation encoder (the
shared ObservationEncoder: state and goal vectors, and cameras when the robot has them), and
pi_old, a frozen copy of the policy (the proximal policy of the clip). The policy is
DreamerV3's bounded normal (tanh mean, bounded std) whose samples are clipped to [-1, 1]; the
log-probabilities are those of the actions as stored (clipped), like the other agents'.

Loss of one update on a replayed batch of [B, T] sequences. Row t holds o_t, the action a_t
taken after it and the reward r_t received on arriving at o_t, so the transition k: (o_k, a_k)
-> o_{k+1} earns R_k = r_{k+1} (the sparse task reward) and continues with gamma_k = gamma *
(1 - is_terminal_{k+1}). Transitions that cross an episode end (is_last_k, is_first_{k+1}) or
touch a padded row are masked out, and the GAE recursion is cut there.

  A_k, G_k   = GAE-lambda(R, sg V(o_0..o_{T-1}), gamma_k, lambda)       (eq. 10-11 of the paper)
  ratio_k    = pi(a_k | o_k) / pi_old(a_k | o_k)
  S_k        = min(ratio_k A_k, clip(ratio_k, 1 - eps, 1 + eps) A_k), and max(S_k, c A_k) where
               A_k < 0 (dual clip, Ye et al. 2020: bounds stale replayed actions' ratios)
  L_policy   = -mean_k [ S_k + alpha H[pi] ]
  L_value    = mean_k 0.5 (V(o_k) - sg G_k)^2
  L_bc       = mean_{t: is_expert, not is_last} -log pi(a*_t | o_t)        (scale ppo.bc_scale)

Off-policy data, honestly. PPO is on-policy; here the batches come from the replay server's
uniform sequence sampling (the same graph as every agent): actions of many past versions of
the policy (the actors run published weights) and of the expert, stored without their
probabilities. What this implementation does about it:
  * The clip is taken against pi_old, a snapshot of the policy refreshed every
    `ppo.snapshot_every` applied updates (the role PPO's rollout-time policy plays over its
    epochs, and the proximal policy of PPO-EWMA, Hilton et al. 2022, which decouples it from
    the behaviour policy). It bounds how far a run of updates moves pi from pi_old on the
    replayed actions; right after a refresh the ratio is 1 and the step is a plain
    policy-gradient step.
  * The behaviour policy's probabilities are not known, so there are no importance weights
    pi / mu: the surrogate treats the replayed actions as if pi_old had taken them, and GAE
    estimates the advantages of the behaviour mix (bootstrapped with the current V at the
    sequence's last row), not of pi. Lambda < 1 shortens how much of the behaviour's
    continuation a target trusts. This is the bias of running PPO on replay; it is kept, not
    hidden, so the baseline is PPO on the same data stream, not a different algorithm.
  * A replayed action that pi finds far likelier than pi_old did (ratio >> 1: easy when
    neither policy took it and both are narrow) makes a negative-advantage term unbounded,
    and PPO's clip does not act on that side; the dual clip (Ye et al. 2020) caps the term at
    c A (`ppo.dual_clip`, 3).
  * Expert rows enter the PPO and value terms too (`ppo.rl_on_expert`): they carry most of
    the sparse reward early on; LAIfO turns this off (it never sees expert actions).
Advantages are normalised per batch (mean 0, std 1 over the used transitions), PPO's usual.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from myoe_agent.core.conf.config import AgentConfig
from myoe_agent.core.model.distributions import BoundedNormal
from myoe_agent.core.model.encoder import ObservationEncoder
from myoe_agent.core.model.explore import Explore, draw
from myoe_agent.core.model.networks import MLP
from myoe_agent.core.model.returns import gae
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


def clipped_surrogate(logp: Tensor, logp_old: Tensor, advantage: Tensor, eps: float,
                      dual_clip: float = 0.0) -> Tensor:
    """PPO's min(r A, clip(r, 1 - eps, 1 + eps) A), r = exp(logp - logp_old), per element.
    Where r has left [1 - eps, 1 + eps] in the direction A favours, the clipped branch wins and
    the gradient is zero: the update cannot push further. With dual_clip c > 1 (Ye et al.
    2020) a negative advantage's term is also bounded below by c A, so a replayed action that
    pi finds far likelier than pi_old did (r >> 1, common off-policy) cannot dominate the
    batch; log r is capped at 20 so exp cannot overflow."""
    ratio = torch.exp((logp - logp_old.detach()).clamp(max=20.0))
    surrogate = torch.minimum(ratio * advantage, ratio.clamp(1.0 - eps, 1.0 + eps) * advantage)
    if dual_clip > 1.0:
        surrogate = torch.where(advantage < 0, torch.maximum(surrogate, dual_clip * advantage),
                                surrogate)
    return surrogate


def valid_rows(batch: dict[str, Tensor]) -> Tensor:
    """[B, T] bool: rows that hold data. A row is padding when an earlier row of its sequence
    ended an episode (is_last) and no episode started since (is_first); the replay server
    pads short episodes that way and also sends `valid`, which is used when present."""
    first, last = batch["is_first"], batch["is_last"]
    index = torch.arange(first.shape[1], device=first.device).expand_as(first)
    none = torch.full_like(index, -1)
    last_upto = torch.cummax(torch.where(last, index, none), 1).values
    last_before = torch.cat([none[:, :1], last_upto[:, :-1]], 1)  # latest is_last before t
    first_upto = torch.cummax(torch.where(first, index, none), 1).values
    valid = ~((last_before >= 0) & (last_before >= first_upto))
    if "valid" in batch:
        valid = valid & batch["valid"].bool()
    return valid


def valid_transitions(batch: dict[str, Tensor], rows: Tensor) -> Tensor:
    """[B, T-1] bool: transitions o_k -> o_{k+1} inside one episode, both rows real."""
    return rows[:, :-1] & rows[:, 1:] & ~batch["is_last"][:, :-1] & ~batch["is_first"][:, 1:]


def masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    mask = mask.to(x.dtype)
    return (x * mask).sum() / mask.sum().clamp(min=1.0)


def sequence_gae(rewards: Tensor, values: Tensor, terminal: Tensor, used: Tensor,
                 discount: float, lam: float) -> tuple[Tensor, Tensor]:
    """GAE-lambda over replayed sequences: rewards [B, T-1] (R_k of o_k -> o_{k+1}), values
    [B, T] (V(o_k), detached), terminal [B, T-1] (o_{k+1} is terminal), used [B, T-1] (the
    transition exists). An unused transition gets R_k = V(o_k) and gamma_k = 0, so its TD
    error and advantage are 0 and the recursion of the transition before it stops there,
    bootstrapping with V(o_k) (a time limit) unless o_k is terminal."""
    used_f = used.to(values.dtype)
    rewards = torch.where(used, rewards.to(values.dtype), values[:, :-1])
    discounts = discount * (1.0 - terminal.to(values.dtype)) * used_f
    return gae(rewards, values, discounts, lam)


class PPOBCModel(nn.Module):
    """PPO-BC (see the module docstring); LAIfO (core/model/laifo.py) swaps the reward."""

    def __init__(self, spec: RobotSpec, cfg: AgentConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.action_dim = spec.action_dim
        p, h = cfg.ppo, cfg.heads
        kw = dict(norm=h.norm, act=h.act)
        channels_last = cfg.runtime.channels_last
        self.actor_encoder = ObservationEncoder(spec, cfg.encoder, (), channels_last)
        self.policy = MLP(self.actor_encoder.out_size, p.units, p.layers, 2 * spec.action_dim,
                          **kw)
        self.critic_encoder = ObservationEncoder(spec, cfg.encoder, (), channels_last)
        self.value = MLP(self.critic_encoder.out_size, p.units, p.layers, 1, out_scale=0.0,
                         **kw)
        # pi_old: frozen, in the state dict (checkpoints resume it), outside the optimiser
        self.old_encoder = copy.deepcopy(self.actor_encoder).requires_grad_(False)
        self.old_policy = copy.deepcopy(self.policy).requires_grad_(False)
        self.register_buffer("since_snapshot", torch.zeros((), dtype=torch.long))

    # --- the model interface of core/runtime/agent.py
    # -------------------------------------------------

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return self.actor_encoder.vec_keys + self.actor_encoder.img_keys

    def acting_prefixes(self) -> tuple[str, ...]:
        return ("actor_encoder.", "policy.")

    def parameter_groups(self) -> dict[str, nn.Module]:
        return {"encoder": self.actor_encoder, "policy": self.policy,
                "value_encoder": self.critic_encoder, "value": self.value}

    def loss_scales(self) -> dict[str, float]:
        p = self.cfg.ppo
        scales = {"policy": 1.0, "value": p.value_scale}
        if p.bc_scale > 0:
            scales["bc"] = p.bc_scale
        return scales

    def initial_state(self, batch: int, device: torch.device | str) -> dict[str, Tensor]:
        return {"deter": torch.zeros(batch, 0, device=device)}  # feed-forward: no memory

    def act(self, obs: dict[str, Tensor], state: dict[str, Tensor], explore: Explore,
            generator: torch.Generator | None) -> tuple[Tensor, dict[str, Tensor]]:
        dist = self.dist(self.policy(self.embed(self.actor_encoder, obs)))
        return draw(explore, lambda: dist.sample(generator), dist.mode), state  # as drawn

    def losses(self, batch: dict[str, Tensor], generator: torch.Generator | None,
               pretrain: bool = False) -> tuple[dict[str, Tensor], dict]:
        """`pretrain` (demo-only batches): the same terms, on the demos' rows."""
        cfg, p = self.cfg, self.cfg.ppo
        obs = {k: batch[k] for k in self.obs_keys}
        action = batch["action"].float()
        rows = valid_rows(batch)
        trans = valid_transitions(batch, rows)
        dist = self.dist(self.policy(self.embed(self.actor_encoder, obs)))
        logp = dist.log_prob(action)  # [B, T]
        with torch.no_grad():
            old = self.dist(self.old_policy(self.embed(self.old_encoder, obs)))
            logp_old = old.log_prob(action)
        critic_embed = self.embed(self.critic_encoder, obs)
        value = self.value(critic_embed).squeeze(-1).float()  # [B, T]
        rewards, losses, metrics = self.transition_rewards(batch, critic_embed, trans, generator)
        b = cfg.behaviour
        with torch.no_grad():
            advantage, ret = sequence_gae(rewards, value.detach(), batch["is_terminal"][:, 1:],
                                          trans, b.discount, b.lam)
        used = trans if p.rl_on_expert else trans & ~batch["is_expert"][:, :-1]
        if p.advantage_norm:
            advantage = normalise(advantage, used)
        surrogate = clipped_surrogate(logp[:, :-1], logp_old[:, :-1], advantage, p.clip,
                                      p.dual_clip)
        entropy = dist.entropy()[:, :-1]
        losses["policy"] = -masked_mean(surrogate + p.entropy * entropy, used)
        losses["value"] = masked_mean(0.5 * (value[:, :-1] - ret) ** 2, used)
        expert = batch["is_expert"] & ~batch["is_last"] & rows
        if p.bc_scale > 0:
            losses["bc"] = masked_mean(-logp, expert)
        with torch.no_grad():
            log_ratio = (logp - logp_old)[:, :-1].clamp(-20.0, 20.0)
            clipped = (log_ratio.exp() - 1.0).abs() > p.clip
            metrics.update({
                "ppo/return": masked_mean(ret, used), "ppo/value": masked_mean(value[:, :-1],
                                                                               used),
                "ppo/reward": masked_mean(rewards.float(), used),
                "ppo/ratio": masked_mean(log_ratio.exp(), used),
                "ppo/clip_fraction": masked_mean(clipped.float(), used),
                "ppo/approx_kl": masked_mean((log_ratio.exp() - 1.0) - log_ratio, used),
                "ppo/entropy": masked_mean(entropy, used),
                "ppo/transitions": used.float().mean(), "bc/fraction": expert.float().mean(),
                "bc/mean_error": masked_mean(((dist.mean - action) ** 2).sum(-1), expert)})
        return losses, metrics

    def transition_rewards(self, batch: dict[str, Tensor], critic_embed: Tensor, trans: Tensor,
                           generator: torch.Generator | None) -> tuple[Tensor, dict, dict]:
        """R_k [B, T-1] of the transitions o_k -> o_{k+1}, extra losses and metrics: PPO-BC
        learns from the sparse task reward as replayed."""
        return batch["reward"][:, 1:].float(), {}, {}

    @torch.no_grad()
    def after_update(self, applied: bool) -> None:
        """pi_old <- pi every `ppo.snapshot_every` applied updates."""
        if not applied:
            return
        self.since_snapshot += 1
        if int(self.since_snapshot) >= self.cfg.ppo.snapshot_every:
            self.refresh_snapshot()

    @torch.no_grad()
    def refresh_snapshot(self) -> None:
        for old, new in ((self.old_encoder, self.actor_encoder), (self.old_policy, self.policy)):
            for a, b in zip(old.parameters(), new.parameters()):
                a.copy_(b)
        self.since_snapshot.zero_()

    # --- helpers ------------------------------------------------------------------------------

    def dist(self, raw: Tensor) -> BoundedNormal:
        return BoundedNormal(raw, self.cfg.heads.policy_min_std, self.cfg.heads.policy_max_std)

    def embed(self, encoder: ObservationEncoder, obs: dict[str, Tensor]) -> Tensor:
        """The encoder over any leading dims ([B] or [B, T])."""
        key = self.obs_keys[0]
        lead = obs[key].shape[:-3 if key.startswith("image/") else -1]
        flat = {k: obs[k].reshape(-1, *obs[k].shape[len(lead):]) for k in self.obs_keys}
        return encoder(flat).reshape(*lead, -1)


def normalise(advantage: Tensor, mask: Tensor) -> Tensor:
    """(A - mean) / std over the masked entries (unchanged when fewer than two)."""
    count = mask.sum()
    if int(count) < 2:
        return advantage
    m = mask.to(advantage.dtype)
    mean = (advantage * m).sum() / count
    std = torch.sqrt((((advantage - mean) * m) ** 2).sum() / (count - 1))
    return (advantage - mean) / (std + 1e-8)
