"""TD errors, GAE-lambda advantages and lambda-returns (paper eq. 10-11).

Conventions (the last axis is time): rewards[..., k] and discounts[..., k] belong to the
transition s_k -> s_{k+1}, k = 0..H-1; values[..., k] = V(s_k), k = 0..H. A discount is gamma
times the probability that s_{k+1} continues the episode.
"""

from __future__ import annotations

import torch

Tensor = torch.Tensor


def _check(rewards: Tensor, values: Tensor, discounts: Tensor) -> None:
    if rewards.shape != discounts.shape:
        raise ValueError(f"rewards {tuple(rewards.shape)} and discounts "
                         f"{tuple(discounts.shape)} must have the same shape")
    if values.shape[:-1] != rewards.shape[:-1] or values.shape[-1] != rewards.shape[-1] + 1:
        raise ValueError(f"values {tuple(values.shape)} need one more step than rewards "
                         f"{tuple(rewards.shape)}")


def td_errors(rewards: Tensor, values: Tensor, discounts: Tensor) -> Tensor:
    """delta_k = R_k + gamma_k V(s_{k+1}) - V(s_k) (eq. 10)."""
    _check(rewards, values, discounts)
    return rewards + discounts * values[..., 1:] - values[..., :-1]


def gae(rewards: Tensor, values: Tensor, discounts: Tensor,
        lam: float | Tensor) -> tuple[Tensor, Tensor]:
    """GAE-lambda (eq. 11): A_k = sum_j (gamma lambda)^j delta_{k+j}; returns G_k = A_k + V(s_k).
    lambda = 0 gives one-step TD targets, lambda = 1 the Monte Carlo return bootstrapped with
    the last value; a tensor shaped like `rewards` gives each transition its own lambda (0
    where G_k must bootstrap from V(s_{k+1}) alone, as at an episode's end on replayed
    sequences). Returns (advantages, returns), both shaped like `rewards`."""
    if isinstance(lam, Tensor):
        if lam.shape != rewards.shape or not bool(((lam >= 0) & (lam <= 1)).all()):
            raise ValueError(f"per-transition lambdas must be shaped like the rewards "
                             f"{tuple(rewards.shape)} and lie in [0, 1]")
        lam_at = lam.unbind(-1)
    elif not 0.0 <= lam <= 1.0:
        raise ValueError(f"lambda must lie in [0, 1], got {lam}")
    else:
        lam_at = [lam] * rewards.shape[-1]
    delta = td_errors(rewards, values, discounts)
    advantages = torch.empty_like(delta)
    running = torch.zeros_like(delta[..., 0])
    for k in reversed(range(delta.shape[-1])):
        running = delta[..., k] + discounts[..., k] * lam_at[k] * running
        advantages[..., k] = running
    return advantages, advantages + values[..., :-1]


def replay_returns(reward: Tensor, boot: Tensor, is_last: Tensor, is_terminal: Tensor,
                   valid: Tensor, discount: float, lam: float) -> tuple[Tensor, Tensor]:
    """Lambda-returns (eq. 11) along replayed sequences [B, T] for the replay value loss (the
    reference's `repval`): reward[:, t] is received on arriving at step t (episode format), so
    G_t = r_{t+1} + gamma_{t+1} ((1 - lambda_{t+1}) boot_{t+1} + lambda_{t+1} G_{t+1}), t < T-1,
    with G_{T-1} = boot_{T-1}, gamma_{t+1} = discount (0 where step t+1 is terminal) and
    lambda_{t+1} = lam but 0 where step t+1 ends its episode or the sequence's real rows (the
    replay pads short episodes: `valid`), so a return never reads past an episode's end.
    Returns (G [B, T-1], weight [B, T-1]): weight 1 where G_t is a return of step t, 0 at an
    episode's last step and on padding."""
    valid = valid.bool()
    after = torch.cat([valid[:, 1:], torch.ones_like(valid[:, :1])], 1)
    end = (is_last.bool() | ~valid | ~after).float()
    reward = torch.where(valid, reward.float(), 0.0)  # padding may hold anything
    boot = torch.where(valid, boot.float(), 0.0)
    gamma = discount * (1.0 - is_terminal.float()[:, 1:])
    _, ret = gae(reward[:, 1:], boot, gamma, lam * (1.0 - end[:, 1:]))
    return ret, 1.0 - end[:, :-1]
