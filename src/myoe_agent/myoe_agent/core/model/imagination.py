"""Imagination (paper eq. 8): H steps from replayed posterior states with the current policy,
rolling the representation prior with the policy's actions and the preference prior with the
goal query. Runs without gradients: imagined states are fixed inputs to the actor-critic, which
evaluates the policy on them again in one batched call (cheaper on CPU than keeping H + 1
small graphs).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from myoe_agent.core.model.distributions import BoundedNormal, normal
from myoe_agent.core.model.qmop_ssm import QMoPSSM, State

Tensor = torch.Tensor


@torch.no_grad()
def imagine(ssm: QMoPSSM, policy: Callable[[Tensor], BoundedNormal], start: State,
            query: Tensor, horizon: int, action_dim: int,
            generator: torch.Generator | None,
            features: Callable[[State], Tensor] | None = None) -> dict[str, Tensor]:
    """Roll out from `start` ({key: [N, ...]}) with a fixed goal query [N, Q].

    `policy` maps policy features (`features(state)`, default the SSM's) to the action
    distribution. Returns every state key as
    [N, H+1, ...] (index 0 is the start), "action" [N, H+1, A] (sampled at each state,
    unclipped; the dynamics see it clipped to [-1, 1]) and the raw priors "prior" and "pprior"
    [N, H, raw] of states 1..H.
    """
    if horizon < 1:
        raise ValueError(f"the imagination horizon must be at least 1, got {horizon}")
    features = features or ssm.policy_features
    n = query.shape[0]
    ctx = ssm.imagine_context(query)
    noise = ssm.latent.noise((horizon, n), generator, query)
    pnoise = ssm.latent.noise((horizon, n), generator, query) if ssm.preference else None
    act_noise = normal((horizon + 1, n, action_dim), generator, query)
    states, actions, raws = [start], [], []
    state = start
    for k in range(horizon + 1):
        actions.append(policy(features(state)).sample_with(act_noise[k]))
        if k == horizon:
            break
        state, raw = ssm.imagine_step(state, actions[-1].clamp(-1.0, 1.0), ctx, noise[k],
                                      None if pnoise is None else pnoise[k])
        states.append(state)
        raws.append(raw)
    traj = {key: torch.stack([s[key] for s in states], 1) for key in start}
    traj.update({key: torch.stack([r[key] for r in raws], 1) for key in raws[0]})
    traj["action"] = torch.stack(actions, 1)
    return traj
