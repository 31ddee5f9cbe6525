"""Can the preference regret act? Figures of one learner's regret on imagined trajectories.

The regret of eq. 9, -(r^p - r^o), shapes the policy only if it varies with what the policy
does: if r^p is the same whatever the imagined actions (a preference prior that is not driven
by them, preference_core "separate"), the term is r^o minus a constant and only rescales the
reward. `probe_batch` imagines from one replayed batch exactly as an update does (eq. 8) and
measures, per imagined step:

- the spread of r^o, r^p, r^p - r^o and the latent form D(p(s^p), p(s^o)) within the batch,
  and their correlation with r^o;
- their sensitivity to the actions: the same trajectories rolled again open-loop from the same
  starts with the same latent noise, once with the imagined actions (which must reproduce the
  trajectory: `reroll_error`) and once with the actions perturbed by N(0, perturb^2); the mean
  |change| of each quantity. With preference_core "separate" the change of r^p is exactly 0;
- what the regret does to the policy's gradient: the advantages (eq. 10-11, the agent's own
  critic and discounts) with R of eq. 9 (the regret in the config's form, at its scale, or at
  1 for myoe_noregret) against R without the regret term: their correlation and the std of
  their difference relative to the std of the advantages without it (0: the regret changes
  nothing the policy is trained on);
- whether the preference reaches the policy: the mean |change| of the policy's mode when the
  preference states s^p are permuted across the batch (exactly 0 for an obs-only policy).

The lab's myoe_lab/regret_probe.py runs it on a cell's checkpoint and replay.
"""

from __future__ import annotations

import torch

from myoe_agent.core.model.imagination import imagine
from myoe_agent.core.model.preference_regret import (
    intrinsic_reward,
    latent_regret,
    preference_regret,
)
from myoe_agent.core.model.qmop_ssm import QMoPSSM, State
from myoe_agent.core.model.returns import gae

Tensor = torch.Tensor

QUANTITIES = ("reward_rep", "reward_pref", "regret_reward", "regret_latent")


def rewards_along(model, traj: dict[str, Tensor]) -> dict[str, Tensor]:
    """r^o, r^p, r^p - r^o and D(p(s^p), p(s^o)) of states 1..H, each [N, H]."""
    wm, ssm = model.wm, model.wm.ssm
    r_o = wm.reward_value(ssm.rep_features(traj)[:, 1:]).float()
    r_p = wm.reward_value(ssm.pref_features(traj)[:, 1:]).float()
    return {"reward_rep": r_o, "reward_pref": r_p,
            "regret_reward": preference_regret(r_o, r_p),  # eq. 9's term
            "regret_latent": latent_regret(ssm.latent, traj["prior"], traj["pprior"],
                                           wm.cfg.wm_loss.distance)}


def roll_open_loop(ssm: QMoPSSM, start: State, actions: Tensor, query: Tensor, noise: Tensor,
                   pnoise: Tensor) -> dict[str, Tensor]:
    """The imagination of eq. 8 with given actions [N, H, A] instead of the policy's, and given
    latent noise [H, N, ...]; returns what `imagine` returns, less "action"."""
    ctx = ssm.imagine_context(query)
    states, raws, state = [start], [], start
    for k in range(actions.shape[1]):
        state, raw = ssm.imagine_step(state, actions[:, k].clamp(-1.0, 1.0), ctx, noise[k],
                                      pnoise[k])
        states.append(state)
        raws.append(raw)
    traj = {key: torch.stack([s[key] for s in states], 1) for key in start}
    traj.update({key: torch.stack([r[key] for r in raws], 1) for key in raws[0]})
    return traj


def _corr(a: Tensor, b: Tensor) -> float:
    a, b = a.flatten() - a.mean(), b.flatten() - b.mean()
    denom = float(a.norm() * b.norm())
    return float((a * b).sum()) / denom if denom > 0 else float("nan")


@torch.no_grad()
def probe_batch(model, batch: dict[str, Tensor], seed: int = 0,
                perturb: float = 0.3) -> dict[str, float]:
    """The probe's figures on one batch of replayed sequences (the agent's tensors, as
    Agent.batch_tensors makes them) for a MYOE model (core.model.myoe_model). Keys: `mean/<q>`,
    `std/<q>`, `corr_rep/<q>`, `sensitivity/<q>` for each quantity of QUANTITIES, plus
    `reroll_error`, `advantage_corr`, `advantage_change` and `policy_pref_sensitivity`. With
    behaviour.regret_norm the probe moves the model's running regret scale as an update would:
    probe a loaded copy, not the learner's model."""
    ssm = model.wm.ssm
    if not ssm.preference:
        raise ValueError("this agent has no preference branch (Drm-BC, MBC): it has no regret "
                         "to probe")
    if perturb <= 0:
        raise ValueError(f"perturb must be positive, got {perturb}")
    device = batch["action"].device
    gen = torch.Generator(device=device).manual_seed(seed)
    b = batch["action"].shape[0]
    seq = model.wm.posterior(batch, ssm.initial(b, device), gen)
    start, query, _, _ = model._starts(seq, batch, gen)
    horizon, action_dim = model.cfg.behaviour.horizon, model.action_dim
    before = gen.get_state()
    traj = imagine(ssm, model.ac.dist, start, query, horizon, action_dim, gen,
                   features=model.wm.policy_features)
    gen.set_state(before)  # the same latent noise as imagine() drew, in its order
    n = query.shape[0]
    noise = ssm.latent.noise((horizon, n), gen, query)
    pnoise = ssm.latent.noise((horizon, n), gen, query)
    actions = traj["action"][:, :horizon]
    base = rewards_along(model, traj)
    again = rewards_along(model, roll_open_loop(ssm, start, actions, query, noise, pnoise))
    delta = perturb * torch.randn(actions.shape, generator=gen, device=device)
    moved = rewards_along(model, roll_open_loop(ssm, start, actions + delta, query, noise,
                                                pnoise))
    out = {"reroll_error": max(float((again[q] - base[q]).abs().max()) for q in QUANTITIES)}
    for q in QUANTITIES:
        out[f"mean/{q}"] = float(base[q].mean())
        out[f"std/{q}"] = float(base[q].std())
        out[f"corr_rep/{q}"] = _corr(base[q], base["reward_rep"])
        out[f"sensitivity/{q}"] = float((moved[q] - again[q]).abs().mean())
    out.update(_advantage_effect(model, traj))
    out["policy_pref_sensitivity"] = _policy_pref_sensitivity(model, traj, gen)
    return out


def _advantage_effect(model, traj: dict[str, Tensor]) -> dict[str, float]:
    """Advantages with and without the regret term, on the same values and discounts."""
    ac, cfg = model.ac, model.ac.cfg
    parts = ac.trajectory_rewards(traj, model.wm)  # the regret in the config's form
    without = intrinsic_reward(parts["reward_rep"], None, parts["state_entropy"],
                               cfg.reward_scale, 0.0, cfg.state_entropy_scale)
    with_regret = without - (cfg.regret_scale or 1.0) * parts["regret"]  # eq. 9
    _, value, slow = ac.critic(model.wm.ssm.rep_features(traj))
    target = slow if cfg.slow_target else value
    discount = cfg.discount * parts["cont"]
    adv_with, _ = gae(with_regret, target, discount, cfg.lam)  # eq. 10-11
    adv_without, _ = gae(without, target, discount, cfg.lam)
    spread = float(adv_without.std())
    change = float((adv_with - adv_without).std())
    return {"advantage_corr": _corr(adv_with, adv_without),
            "advantage_change": change / spread if spread > 0 else float("nan")}


def _policy_pref_sensitivity(model, traj: dict[str, Tensor], gen: torch.Generator) -> float:
    """Mean |change| of the policy's mode on the imagined states when s^p is permuted across
    trajectories (does pi read s^p at all?)."""
    state = {k: traj[k].flatten(0, 1) for k in model.wm.ssm.state_keys}
    perm = torch.randperm(state["pstoch"].shape[0], generator=gen,
                          device=gen.device).to(state["pstoch"].device)
    shuffled = dict(state, pstoch=state["pstoch"][perm])
    if "pdeter" in state:
        shuffled["pdeter"] = state["pdeter"][perm]
    mode = model.ac.dist(model.wm.policy_features(state)).mode()
    other = model.ac.dist(model.wm.policy_features(shuffled)).mode()
    return float((mode - other).abs().mean())
