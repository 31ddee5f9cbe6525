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
        lam: float) -> tuple[Tensor, Tensor]:
    """GAE-lambda (eq. 11): A_k = sum_j (gamma lambda)^j delta_{k+j}; returns G_k = A_k + V(s_k).
    lambda = 0 gives one-step TD targets, lambda = 1 the Monte Carlo return bootstrapped with
    the last value. Returns (advantages, returns), both shaped like `rewards`."""
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"lambda must lie in [0, 1], got {lam}")
    delta = td_errors(rewards, values, discounts)
    advantages = torch.empty_like(delta)
    running = torch.zeros_like(delta[..., 0])
    for k in reversed(range(delta.shape[-1])):
        running = delta[..., k] + discounts[..., k] * lam * running
        advantages[..., k] = running
    return advantages, advantages + values[..., :-1]
