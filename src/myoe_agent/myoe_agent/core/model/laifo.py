"""LAIfO, a model-free baseline of the paper: adversarial imitation from observations
(Giammarino et al. 2024, "Adversarial imitation learning from visual observations using latent
information"; GAIL, Ho and Ermon 2016; GAIfO, Torabi et al. 2018) with PPO as the paper runs
it ("PPO with adversarial IL"), the same PPO code as PPO-BC (core/model/ppo_bc.py).

A discriminator D(x_t, x_{t+1}) = sigmoid(f(x_t, x_{t+1})) tells expert state transitions (the
is_expert rows of the batch) from the agent's (all other rows); x is the symlog of the state
(and goal) vector, or, for camera-only robots (`ail.disc_input` "latent"), the critic
encoder's embedding with its gradient stopped (LAIfO's latent; the encoder is trained by the
value loss only). It never sees an action, and with `ppo.rl_on_expert` off (this agent's
default) the policy and value terms skip expert rows: no expert action reaches any loss.

  L_disc = mean_expert -log D + mean_agent -log(1 - D) + lambda_gp E[(||grad_x^ f(x^)|| - 1)^2]
           (x^ between an expert and an agent pair, WGAN-GP; LAIfO's gradient penalty, 10)
  R_k    = ail.reward_scale * -log(1 - D(x_k, x_{k+1})) + ail.task_reward * r_{k+1}
           (-log(1 - D) = softplus(f): GAIL's reward form, LAIfO's; the sparse task reward is
           added as in the paper's RL-from-demonstrations setting, where every agent has it;
           ail.task_reward 0 gives pure imitation from observation)

PPO then runs on R with GAE-lambda over the replayed sequences, off-policy as described in
core/model/ppo_bc.py. The discriminator is computed in float32 (the gradient penalty's double
backward) and its loss is one more term of the same update.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from myoe_agent.core.conf.config import AgentConfig
from myoe_agent.core.model.distributions import symlog, uniform
from myoe_agent.core.model.networks import MLP
from myoe_agent.core.model.ppo_bc import PPOBCModel, masked_mean
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


def discriminator_loss(logits_expert: Tensor, logits_agent: Tensor) -> Tensor:
    """Binary cross-entropy, expert label 1, agent label 0, each class averaged on its own
    (a class absent from the batch adds nothing)."""
    loss = logits_expert.new_zeros(())
    if logits_expert.numel():
        loss = loss + F.softplus(-logits_expert).mean()  # -log sigmoid(f)
    if logits_agent.numel():
        loss = loss + F.softplus(logits_agent).mean()  # -log(1 - sigmoid(f))
    return loss


def imitation_reward(logits: Tensor) -> Tensor:
    """-log(1 - D) = softplus(f): large where the transition looks like the expert's."""
    return F.softplus(logits)


class Discriminator(nn.Module):
    """f(x_t, x_{t+1}), the logit of D."""

    def __init__(self, inp: int, units: int, layers: int, norm: str, act: str) -> None:
        super().__init__()
        self.net = MLP(2 * inp, units, layers, 1, norm=norm, act=act)

    def forward(self, pairs: Tensor) -> Tensor:
        return self.net(pairs).squeeze(-1)

    def gradient_penalty(self, expert: Tensor, agent: Tensor,
                         generator: torch.Generator | None) -> Tensor:
        """E[(||grad f(x^)|| - 1)^2] at x^ = u x_expert + (1 - u) x_agent, u ~ U(0, 1), for
        as many random pairs of one expert and one agent transition as the smaller class has."""
        n = min(len(expert), len(agent))
        if n == 0:
            return expert.new_zeros(())
        device = generator.device if generator is not None else "cpu"
        pick_e = torch.randperm(len(expert), generator=generator, device=device)[:n]
        pick_a = torch.randperm(len(agent), generator=generator, device=device)[:n]
        e, a = expert[pick_e.to(expert.device)], agent[pick_a.to(agent.device)]
        u = uniform((n, 1), generator, e)
        mixed = (u * e + (1.0 - u) * a).requires_grad_(True)
        (grad,) = torch.autograd.grad(self(mixed).sum(), mixed, create_graph=True)
        return ((grad.norm(dim=-1) - 1.0) ** 2).mean()


class LAIfOModel(PPOBCModel):
    """PPO on the discriminator's reward (see the module docstring)."""

    def __init__(self, spec: RobotSpec, cfg: AgentConfig) -> None:
        super().__init__(spec, cfg)
        a, h = cfg.ail, cfg.heads
        mode = a.disc_input
        if mode == "auto":
            mode = "vector" if self.critic_encoder.vec_keys else "latent"
        if mode == "vector" and not self.critic_encoder.vec_keys:
            raise ValueError("ail.disc_input 'vector' needs a state or goal vector; this robot "
                             "has cameras only (use 'latent' or 'auto')")
        self.disc_mode = mode
        inp = (sum(spec.observation_shapes()[k][0] for k in self.critic_encoder.vec_keys)
               if mode == "vector" else self.critic_encoder.out_size)
        self.discriminator = Discriminator(inp, a.units, a.layers, h.norm, h.act)

    def parameter_groups(self) -> dict[str, nn.Module]:
        return dict(super().parameter_groups(), discriminator=self.discriminator)

    def loss_scales(self) -> dict[str, float]:
        return dict(super().loss_scales(), disc=self.cfg.ail.disc_scale)

    def disc_features(self, batch: dict[str, Tensor], critic_embed: Tensor) -> Tensor:
        """x_t [B, T, D], without gradient to anything but the discriminator."""
        if self.disc_mode == "vector":
            x = torch.cat([batch[k].float() for k in self.critic_encoder.vec_keys], -1)
            return symlog(x)
        return critic_embed.detach().float()

    def transition_rewards(self, batch: dict[str, Tensor], critic_embed: Tensor, trans: Tensor,
                           generator: torch.Generator | None) -> tuple[Tensor, dict, dict]:
        a = self.cfg.ail
        with torch.autocast(critic_embed.device.type, enabled=False):
            x = self.disc_features(batch, critic_embed)
            pairs = torch.cat([x[:, :-1], x[:, 1:]], -1)  # [B, T-1, 2D]
            logits = self.discriminator(pairs)
            expert = trans & batch["is_expert"][:, :-1]
            agent = trans & ~batch["is_expert"][:, :-1]
            loss = discriminator_loss(logits[expert], logits[agent])
            if a.grad_penalty > 0:
                loss = loss + a.grad_penalty * self.discriminator.gradient_penalty(
                    pairs[expert], pairs[agent], generator)
        with torch.no_grad():
            imitation = imitation_reward(logits.detach())
            reward = a.reward_scale * imitation + a.task_reward * batch["reward"][:, 1:].float()
            d = torch.sigmoid(logits.detach())
            metrics = {"ail/d_expert": masked_mean(d, expert),
                       "ail/d_agent": masked_mean(d, agent),
                       "ail/reward_expert": masked_mean(imitation, expert),
                       "ail/reward_agent": masked_mean(imitation, agent),
                       "ail/expert_fraction": masked_mean(expert.float(), trans)}
        return reward, {"disc": loss}, metrics
