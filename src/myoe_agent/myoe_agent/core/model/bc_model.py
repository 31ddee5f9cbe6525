"""Self-supervised behaviour cloning baselines of the paper (MBC, MBC-RNN, MBC-VAE): clone the
actions of expert steps and of the agent's own successful trajectories (rho > 0).

They share the observation encoder, the agent API, the optimiser and the batches with MYOE, so
the comparison is on equal terms. MBC: MLP policy on the encoded observation. MBC-RNN: a GRU
over the encoded observations. MBC-VAE: a conditional VAE over actions, p(a | e, z) with
prior N(0, I) and posterior q(z | e, a*) (robomimic's BC-VAE).
"""

from __future__ import annotations

import torch
from torch import nn

from myoe_agent.core.conf.config import AgentConfig
from myoe_agent.core.model.distributions import BoundedNormal, Gaussian, normal
from myoe_agent.core.model.encoder import ObservationEncoder
from myoe_agent.core.model.explore import Explore, any_row, draw
from myoe_agent.core.model.networks import MLP
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


class BCModel(nn.Module):
    def __init__(self, spec: RobotSpec, cfg: AgentConfig) -> None:
        super().__init__()
        self.cfg, self.kind = cfg, cfg.bc.kind
        self.action_dim = spec.action_dim
        self.encoder = ObservationEncoder(spec, cfg.encoder, (), cfg.runtime.channels_last)
        bc, h = cfg.bc, cfg.heads
        kw = dict(norm=h.norm, act=h.act)
        inp = self.encoder.out_size
        if self.kind == "rnn":
            self.rnn = nn.GRUCell(inp, bc.units)
            inp = bc.units
        if self.kind == "vae":
            self.posterior = MLP(inp + spec.action_dim, bc.units, bc.layers, 2 * bc.latent, **kw)
            inp += bc.latent
        self.policy = MLP(inp, bc.units, bc.layers, 2 * spec.action_dim, **kw)

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return self.encoder.vec_keys + self.encoder.img_keys

    def acting_prefixes(self) -> tuple[str, ...]:
        return ("encoder.", "rnn.", "policy.")

    def parameter_groups(self) -> dict[str, nn.Module]:
        groups = {"encoder": self.encoder, "policy": self.policy}
        for name in ("rnn", "posterior"):
            if hasattr(self, name):
                groups[name] = getattr(self, name)
        return groups

    def loss_scales(self) -> dict[str, float]:
        return {"bc": 1.0, "kl": self.cfg.bc.kl_scale} if self.kind == "vae" else {"bc": 1.0}

    def initial_state(self, batch: int, device: torch.device | str) -> dict[str, Tensor]:
        return {"deter": torch.zeros(batch, self.cfg.bc.units if self.kind == "rnn" else 0,
                                     device=device)}

    def _dist(self, feat: Tensor) -> BoundedNormal:
        return BoundedNormal(self.policy(feat), self.cfg.heads.policy_min_std,
                             self.cfg.heads.policy_max_std)

    def _embed(self, obs: dict[str, Tensor]) -> Tensor:
        key = self.obs_keys[0]
        lead = obs[key].shape[:-3 if key.startswith("image/") else -1]
        flat = {k: obs[k].reshape(-1, *obs[k].shape[len(lead):]) for k in self.obs_keys}
        return self.encoder(flat).reshape(*lead, -1)

    def act(self, obs: dict[str, Tensor], state: dict[str, Tensor], explore: Explore,
            generator: torch.Generator | None) -> tuple[Tensor, dict[str, Tensor]]:
        feat = self._embed(obs)
        if self.kind == "rnn":
            keep = (~obs["is_first"]).float().unsqueeze(-1)
            state = {"deter": self.rnn(feat, state["deter"] * keep)}
            feat = state["deter"]
        if self.kind == "vae":
            z = torch.zeros(feat.shape[0], self.cfg.bc.latent, device=feat.device)
            if any_row(explore):
                z = draw(explore, lambda: normal(z.shape, generator, feat), lambda: z)
            feat = torch.cat([feat, z], -1)
        dist = self._dist(feat)
        if self.kind == "vae":
            return dist.mode().clamp(-1.0, 1.0), state
        return draw(explore, lambda: dist.sample(generator), dist.mode), state  # as drawn

    def losses(self, batch: dict[str, Tensor], generator: torch.Generator | None,
               pretrain: bool = False) -> tuple[dict[str, Tensor], dict]:
        """BC losses; `pretrain` (demo-only batches) changes nothing: cloning is all MBC does."""
        feat = self._embed({k: batch[k] for k in self.obs_keys})
        if self.kind == "rnn":
            feat = self._unroll(feat, batch["is_first"])
        target = batch["action"].float()
        mask = batch["is_expert"]
        if not self.cfg.bc.positive_only_expert:
            mask = mask | (batch["rho"] > 0)
        mask = (mask & ~batch["is_last"] & batch["valid"]).float()
        count = mask.sum().clamp(min=1.0)
        losses: dict[str, Tensor] = {}
        if self.kind == "vae":
            post = Gaussian(self.posterior(torch.cat([feat, target], -1)), 0.01)
            z = post.sample(generator)
            kl = (0.5 * (post.std ** 2 + post.mean ** 2 - 1.0) - torch.log(post.std)).sum(-1)
            losses["kl"] = (mask * kl).sum() / count  # KL[q(z | e, a*) || N(0, I)]
            feat = torch.cat([feat, z], -1)
        nll = -self._dist(feat).log_prob(target)
        losses["bc"] = (mask * nll).sum() / count
        return losses, {"bc/fraction": mask.mean()}

    def _unroll(self, feat: Tensor, is_first: Tensor) -> Tensor:
        hidden = torch.zeros(feat.shape[0], self.cfg.bc.units, device=feat.device,
                             dtype=feat.dtype)
        outs = []
        for t in range(feat.shape[1]):
            keep = (~is_first[:, t]).to(hidden.dtype).unsqueeze(-1)
            hidden = self.rnn(feat[:, t], hidden * keep)
            outs.append(hidden)
        return torch.stack(outs, 1)

    def after_update(self, applied: bool) -> None:
        """Nothing to update outside the optimiser."""
