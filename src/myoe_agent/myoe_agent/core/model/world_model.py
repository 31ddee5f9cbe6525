"""The world model: encoders, QMoP-SSM, decoder, shared reward head and continue head, with the
free-energy loss of paper eq. 4a-4f and the mixture objective of eq. 6 over replayed batches.

Batch tensors are [B, T, ...]: observation keys, "action" (normalised to [-1, 1]), "reward",
"is_first", "is_terminal", "rho" (episode format, core/data/episode.py).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from myoe_agent.core.conf.config import AgentConfig
from myoe_agent.core.model import world_model_loss as wml
from myoe_agent.core.model.distributions import symlog
from myoe_agent.core.model.encoder import ObservationDecoder, ObservationEncoder, QueryEncoder
from myoe_agent.core.model.networks import MLP
from myoe_agent.core.model.qmop_ssm import QMoPSSM, State
from myoe_agent.core.model.scalar_heads import reward_head
from myoe_robot_interface.spec import RobotSpec

Tensor = torch.Tensor


class WorldModel(nn.Module):
    def __init__(self, spec: RobotSpec, cfg: AgentConfig) -> None:
        super().__init__()
        self.cfg = cfg
        goal_images, last = cfg.query.goal_image_keys, cfg.runtime.channels_last
        self.encoder = ObservationEncoder(spec, cfg.encoder, goal_images, last)
        self.query = QueryEncoder(spec, cfg.query, cfg.encoder)
        self.obs_keys = self.encoder.vec_keys + self.encoder.img_keys + tuple(goal_images)
        self.ssm = QMoPSSM(cfg.ssm, self.encoder.out_size, self.query.out_size, spec.action_dim)
        feat, h = self.ssm.rep_size, cfg.heads
        self.decoder = ObservationDecoder(spec, feat, cfg.encoder, h, goal_images, last)
        self.reward = reward_head(feat, h)  # heads.reward_loss: mse, symlog_mse or twohot
        self.cont = MLP(feat, h.units, h.layers, 1, norm=h.norm, act=h.act)

    @property
    def obs_policy_input(self) -> bool:
        """heads.policy_input "latent_obs", "obs" or "obs_pref", for a robot with vector
        observations (one with cameras only acts on the latent)."""
        return self.cfg.heads.policy_input in ("latent_obs", "obs", "obs_pref") \
            and bool(self.decoder.vec_keys)

    @property
    def latent_policy_input(self) -> bool:
        return not (self.obs_policy_input and self.cfg.heads.policy_input in ("obs", "obs_pref"))

    @property
    def pref_policy_input(self) -> bool:
        """"obs_pref": the observation plus the preference state s^p (not h)."""
        return self.obs_policy_input and self.cfg.heads.policy_input == "obs_pref"

    @property
    def policy_size(self) -> int:
        latent = self.ssm.policy_size if self.latent_policy_input else 0
        pref = self.ssm.latent.feature_size if self.pref_policy_input else 0
        return latent + pref + (sum(self.decoder.vec_sizes) if self.obs_policy_input else 0)

    def policy_features(self, state: dict[str, Tensor],
                        obs: dict[str, Tensor] | None = None) -> Tensor:
        """The policy's input (heads.policy_input): the SSM's policy features ("latent"), with
        "latent_obs" also the (symlog) vector observation, with "obs" that alone, with
        "obs_pref" that and the preference state s^p (eq. 8's s^p without h): `obs`'s when
        given (acting, replayed rows), else (imagined states) the decoder's reconstruction
        from [h, s^o], without gradient (the decoder learns from eq. 4b only)."""
        if not self.obs_policy_input:
            return self.ssm.policy_features(state)
        if obs is not None:
            x = torch.cat([obs[k].float() for k in self.decoder.vec_keys], -1)
            vec = symlog(x) if self.decoder.symlog else x
        else:
            with torch.no_grad():
                vec = self.decoder.mlp(self.ssm.rep_features(state))
        if self.pref_policy_input:
            pstoch = state["pstoch"]
            return torch.cat([vec.to(pstoch.dtype), pstoch], -1)
        if not self.latent_policy_input:
            return vec.to(state["deter"].dtype)
        feat = self.ssm.policy_features(state)
        return torch.cat([feat, vec.to(feat.dtype)], -1)

    def acting_prefixes(self) -> tuple[str, ...]:
        return ("encoder.", "query.") + tuple("ssm." + p for p in self.ssm.acting_prefixes)

    def embed(self, obs: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
        """(e_t, q_t) for observations with any leading shape."""
        lead = obs[self.obs_keys[0]].shape[:-3 if self.obs_keys[0].startswith("image/") else -1]
        flat = {k: obs[k].reshape(-1, *obs[k].shape[len(lead):]) for k in self.obs_keys}
        n = flat[self.obs_keys[0]].shape[0]
        embed = self.encoder(flat)
        query = self.query(flat, n)
        return embed.reshape(*lead, -1), query.reshape(*lead, -1)

    def reward_value(self, feat: Tensor) -> Tensor:
        """The shared reward head's prediction r = E[p(r | s, h)] (eq. 9: r^o and r^p)."""
        return self.reward.mean(self.reward(feat))

    def continue_prob(self, feat: Tensor) -> Tensor:
        return torch.sigmoid(self.cont(feat).squeeze(-1).float())

    def posterior(self, batch: dict[str, Tensor], state: State,
                  generator: torch.Generator | None) -> dict[str, Tensor]:
        """The filtered posterior sequence of a replayed batch (eq. 2, 3), with its goal
        queries under "query"."""
        embed, query = self.embed({k: batch[k] for k in self.obs_keys})
        action = batch["action"]
        prev_action = torch.cat([torch.zeros_like(action[:, :1]), action[:, :-1]], 1)
        seq = self.ssm.observe(embed, prev_action, query, batch["is_first"], state, generator)
        seq["query"] = query
        return seq

    def loss(self, batch: dict[str, Tensor], state: State,
             generator: torch.Generator | None) -> tuple[dict, dict, dict]:
        """Per-step losses {name: [B, T]}, metrics, and the posterior sequence."""
        obs = {k: batch[k] for k in self.obs_keys}
        seq = self.posterior(batch, state, generator)
        action = batch["action"]
        feat = self.ssm.rep_features(seq)
        losses: dict[str, Tensor] = {}
        b, t = action.shape[:2]
        recon = self.decoder.losses(feat.flatten(0, 1), {k: v.flatten(0, 1)
                                                         for k, v in obs.items()})
        losses["rec"] = sum(recon.values()).reshape(b, t)  # eq. 4b
        losses["rew"] = self.reward.loss(self.reward(feat), batch["reward"])  # eq. 4d
        target = 1.0 - batch["is_terminal"].float()
        losses["con"] = F.binary_cross_entropy_with_logits(
            self.cont(feat).squeeze(-1).float(), target, reduction="none")
        lat, c = self.ssm.latent, self.cfg.wm_loss
        losses["dyn"], losses["rep"] = wml.kl_split(lat, seq["post"], seq["prior"],
                                                    c.free_nats)  # eq. 4c
        if self.ssm.preference:
            losses.update(self._preference_losses(seq, batch["rho"], generator))
        metrics = {f"recon/{k}": v.mean() for k, v in recon.items()}
        metrics["prior_entropy"] = lat.dist(seq["prior"]).entropy().mean()
        metrics["post_entropy"] = lat.dist(seq["post"]).entropy().mean()
        return losses, metrics, seq

    def _preference_losses(self, seq: dict, rho: Tensor,
                           generator: torch.Generator | None) -> dict[str, Tensor]:
        lat, c = self.ssm.latent, self.cfg.wm_loss
        mask = wml.success_mask(rho)
        out: dict[str, Tensor] = {}
        out["prefdyn"], out["prefrep"] = wml.preference_kl(
            lat, seq["ppost"], seq["pprior"], mask, c.free_nats)  # eq. 4e
        if c.distance_form == "paper":
            out["dist"] = wml.preference_distance(lat, seq["ppost"], seq["post"], mask,
                                                  c.distance)  # eq. 4f
        else:
            pdeter = seq["pdeter"] if self.ssm.separate else seq["deter"].detach()
            out["dist"] = wml.reference_contrast(seq["ppost"], seq["pprior"], seq["post"],
                                                 pdeter, seq["deter"], rho)
        out["mixture"] = wml.mixture_objective(lat, seq["pprior"], c.mixture_alpha,
                                               c.mixture_l2, generator)  # eq. 6
        return out
