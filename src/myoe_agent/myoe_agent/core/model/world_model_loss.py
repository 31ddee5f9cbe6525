"""The free-energy objective of the QMoP-SSM (paper eq. 4a-4f) and the mixture objective (eq. 6).

Pure functions of raw distribution parameters [B, T, raw]; each returns per-step losses [B, T]
that the world model averages and scales. m_t = clip(sign(rho_t), 0, 1) marks the steps of
successful trajectories (reference: `klmask`).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from myoe_agent.core.model.distributions import LatentSpace

Tensor = torch.Tensor


def success_mask(rho: Tensor) -> Tensor:
    """m_t = clip(sign(rho_t), 0, 1)."""
    return torch.sign(rho.float()).clamp(0.0, 1.0)


def kl_split(latent: LatentSpace, post: Tensor, prior: Tensor,
             free_nats: float) -> tuple[Tensor, Tensor]:
    """KL[q || p] split as in DreamerV3: dyn trains the prior (sg posterior), rep trains the
    posterior (sg prior); each clipped below at `free_nats` (eq. 4c / 4e)."""
    q, p = latent.dist(post), latent.dist(prior)
    dyn = q.detached().kl(p)
    rep = q.kl(p.detached())
    return dyn.clamp(min=free_nats), rep.clamp(min=free_nats)


def preference_kl(latent: LatentSpace, ppost: Tensor, pprior: Tensor, mask: Tensor,
                  free_nats: float) -> tuple[Tensor, Tensor]:
    """F_p,KL = KL[q(s^p_t | o_t, h_t) || p(s^p_t | s^p_{t-1}, g, h_{t-1})] * m_t (eq. 4e)."""
    dyn, rep = kl_split(latent, ppost, pprior, free_nats)
    return dyn * mask, rep * mask


def distance(x: Tensor, y: Tensor, kind: str) -> Tensor:
    """D between two flat parameter vectors [..., P]: mean squared, negative cosine, or L1."""
    if kind == "mse":
        return ((x - y) ** 2).mean(-1)
    if kind == "l1":
        return (x - y).abs().mean(-1)
    if kind == "neg_cosine":
        return -F.cosine_similarity(x, y, dim=-1, eps=1e-8)
    raise ValueError(f"unknown distance {kind!r}; valid: 'mse', 'neg_cosine', 'l1'")


def preference_distance(latent: LatentSpace, ppost: Tensor, post: Tensor, mask: Tensor,
                        kind: str) -> Tensor:
    """F_dist = D[q(s^p_t | o_t, h_t) || q(s^o_t | o_t, h_t)] * m_t (eq. 4f), on the
    distributions' parameters (probabilities or means); the representation side is a fixed
    target (stop-gradient, as in the reference), so preferences move toward real states."""
    p = latent.dist(ppost).params()
    o = latent.dist(post.detach()).params()
    return distance(p, o, kind) * mask


def reference_contrast(ppost: Tensor, pprior: Tensor, post: Tensor, pdeter: Tensor,
                       deter: Tensor, rho: Tensor) -> Tensor:
    """The reference's variant of eq. 4f: -rho * (cos(pref post, post) + cos(pref prior, post))
    over [deter, logits]; pulls preferences toward real states where rho > 0 and pushes them
    away where rho < 0."""
    target = torch.cat([deter.detach(), post.detach()], -1).float()
    cos_post = F.cosine_similarity(torch.cat([pdeter, ppost], -1).float(), target, -1, 1e-8)
    cos_prior = F.cosine_similarity(torch.cat([pdeter, pprior], -1).float(), target, -1, 1e-8)
    return -rho.float() * (cos_post + cos_prior)


def mixture_objective(latent: LatentSpace, pprior: Tensor, alpha: float, l2: str,
                      generator: torch.Generator | None) -> Tensor:
    """Loss form of eq. 6: -(H[p_bar(s^p_t)] - alpha ||s_bar^p_t||_2), s_bar ~ p_bar (paper),
    or -H + alpha * sum(logits^2) (reference, l2="logits")."""
    dist = latent.dist(pprior)
    if l2 == "sample":
        penalty = torch.linalg.vector_norm(latent.flat(dist.sample(generator)), dim=-1)
    elif l2 == "logits":
        penalty = (pprior.float() ** 2).sum(-1)
    else:
        raise ValueError(f"unknown mixture l2 {l2!r}; valid: 'sample', 'logits'")
    return -dist.entropy() + alpha * penalty
