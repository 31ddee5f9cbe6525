"""The MYOE learner model: QMoP-SSM world model plus preference-regret actor-critic.

One update's losses: the free-energy terms (eq. 4, 6) on the replayed batch, the actor-critic
terms (eq. 9-13b) on trajectories imagined from the replayed posterior states, and the expert
term (eq. 13c) on the replayed states. With `ssm.preference` off this is the Drm-BC baseline.
"""

from __future__ import annotations

import torch
from torch import nn

from myoe_agent.core.conf.config import AgentConfig
from myoe_agent.core.model.actor_critic import ActorCritic
from myoe_agent.core.model.explore import Explore, draw
from myoe_agent.core.model.imagination import imagine
from myoe_agent.core.model.qmop_ssm import State
from myoe_agent.core.model.world_model import WorldModel
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


class MYOEModel(nn.Module):
    def __init__(self, spec: RobotSpec, cfg: AgentConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.action_dim = spec.action_dim
        self.wm = WorldModel(spec, cfg)
        ssm = self.wm.ssm
        self.ac = ActorCritic(self.wm.policy_size, ssm.rep_size, spec.action_dim, cfg.heads,
                              cfg.behaviour)

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return self.wm.obs_keys

    def acting_prefixes(self) -> tuple[str, ...]:
        return tuple("wm." + p for p in self.wm.acting_prefixes()) + ("ac.policy.",)

    def parameter_groups(self) -> dict[str, nn.Module]:
        wm = self.wm
        return {"encoder": wm.encoder, "query": wm.query, "ssm": wm.ssm, "decoder": wm.decoder,
                "reward": wm.reward, "continue": wm.cont, "policy": self.ac.policy,
                "value": self.ac.value}

    def loss_scales(self) -> dict[str, float]:
        w, b = self.cfg.wm_loss, self.cfg.behaviour
        scales = {"rec": w.rec, "rew": w.rew, "con": w.con, "dyn": w.dyn, "rep": w.rep,
                  "policy": b.policy_scale, "value": b.value_scale, "expert": b.expert_scale}
        if self.wm.ssm.preference:
            scales.update(prefdyn=w.prefdyn, prefrep=w.prefrep, dist=w.dist, mixture=w.mixture)
        if b.repval_scale > 0:
            scales["repval"] = b.repval_scale
        return scales

    def initial_state(self, batch: int, device: torch.device | str) -> State:
        state = self.wm.ssm.initial(batch, device)
        state["action"] = torch.zeros(batch, self.action_dim, device=device)
        return state

    def act(self, obs: dict[str, Tensor], state: State, explore: Explore,
            generator: torch.Generator | None) -> tuple[Tensor, State]:
        """The posterior after this observation and the policy's action as drawn (a sample can
        fall outside [-1, 1]; core.runtime.agent clips what it emits)."""
        embed, query = self.wm.embed(obs)
        prev = {k: v for k, v in state.items() if k != "action"}
        new = self.wm.ssm.observe_step(prev, state["action"], embed, query, obs["is_first"],
                                       generator, sample=explore)
        dist = self.ac.dist(self.wm.policy_features(new, obs))
        action = draw(explore, lambda: dist.sample(generator), dist.mode)
        new["action"] = action.clamp(-1.0, 1.0)  # the world model's input: the emitted action
        return action, new  # as drawn; the agent clips what it emits

    def losses(self, batch: dict[str, Tensor], generator: torch.Generator | None,
               pretrain: bool = False) -> tuple[dict[str, Tensor], dict]:
        """Mean loss per name (keys equal loss_scales()) and metrics. `pretrain` (demo-only
        batches before any episode): world model and expert terms only, no imagination."""
        b = batch["action"].shape[0]
        ssm = self.wm.ssm
        wm_losses, metrics, seq = self.wm.loss(batch, ssm.initial(b, batch["action"].device),
                                               generator)
        valid = batch["valid"].float()
        count = valid.sum().clamp(min=1.0)
        losses = {k: (v * valid).sum() / count for k, v in wm_losses.items()}  # real rows only
        if pretrain:
            zero = batch["reward"].new_zeros(())
            losses.update(policy=zero, value=zero)
            if self.cfg.behaviour.repval_scale > 0:
                losses["repval"] = zero
        else:
            losses.update(self._behaviour_losses(seq, batch, generator, metrics))
        feat = self.wm.policy_features(seq, batch)
        if not self.cfg.behaviour.bc_grad_to_model:
            feat = feat.detach()
        mask = self._expert_mask(batch)
        own = mask.bool() & ~batch["is_expert"]  # the agent's own steps (expert_mask positive)
        target = batch["action"]
        if self.cfg.behaviour.expert_drawn:  # the own rows' actions as drawn, not as clipped
            target = torch.where(own.unsqueeze(-1), batch["action_drawn"], target)
        per_row = self.ac.expert_loss(feat, target, mask, generator, own)
        # eq. 13c averaged over every row (paper) or over the masked rows only
        norm = mask.sum().clamp(min=1.0) if self.cfg.behaviour.expert_norm == "mask" \
            else mask.numel()
        losses["expert"] = per_row.sum() / norm
        metrics["expert_fraction"] = mask.mean()
        return losses, metrics

    def _behaviour_losses(self, seq: dict, batch: dict, generator: torch.Generator | None,
                          metrics: dict) -> dict[str, Tensor]:
        """The actor-critic's losses on trajectories imagined from the replayed states (eq.
        8-13b) and, with behaviour.repval_scale, the replay value loss; adds their metrics."""
        ssm = self.wm.ssm
        start, query, start_cont, index = self._starts(seq, batch, generator)
        traj = imagine(ssm, self.ac.dist, start, query, self.cfg.behaviour.horizon,
                       self.action_dim, generator, features=self.wm.policy_features)
        ac_losses, ac_metrics, start_return = self.ac.imagination_losses(traj, self.wm,
                                                                         start_cont)
        losses = {k: v.mean() for k, v in ac_losses.items()}
        metrics.update(ac_metrics)
        if self.cfg.behaviour.repval_scale > 0:
            losses["repval"], repval_metrics = self.ac.replay_value_loss(
                ssm.rep_features(seq), batch, start_return, index)
            metrics.update(repval_metrics)
        return losses

    def _starts(self, seq: dict, batch: dict, generator: torch.Generator | None):
        """Replayed posterior states to imagine from (all B*T, or a random subset), with their
        continuation flags and their flat indices into B*T."""
        keys = self.wm.ssm.state_keys
        flat = {k: seq[k].detach().flatten(0, 1) for k in keys}
        query = seq["query"].detach().flatten(0, 1)
        cont = 1.0 - batch["is_terminal"].float().flatten(0, 1)
        valid = batch["valid"].flatten()
        where = torch.arange(valid.numel(), device=valid.device)
        if not bool(valid.all()):  # padded rows of short episodes are no states to start from
            flat = {key: v[valid] for key, v in flat.items()}
            query, cont, where = query[valid], cont[valid], where[valid]
        n, k = query.shape[0], self.cfg.behaviour.imag_starts
        if 0 < k < n:
            index = torch.randperm(n, generator=generator, device=generator.device
                                   if generator is not None else "cpu")[:k].to(query.device)
            flat = {key: v[index] for key, v in flat.items()}
            query, cont, where = query[index], cont[index], where[index]
        return flat, query, cont, where

    def _expert_mask(self, batch: dict[str, Tensor]) -> Tensor:
        """m_tau of eq. 13c: expert steps (paper), or expert and successful-trajectory steps;
        never the last row, whose action is a placeholder."""
        mask = batch["is_expert"]
        if self.cfg.behaviour.expert_mask == "positive":
            mask = mask | (batch["rho"] > 0)
        return (mask & ~batch["is_last"] & batch["valid"]).float()

    @torch.no_grad()
    def after_update(self, applied: bool) -> None:
        self.ac.after_update(applied)
