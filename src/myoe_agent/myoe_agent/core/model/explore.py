"""Sampled or deterministic, per row: how one forward pass acts for a batch of environments
of which some run training episodes (sampled actions) and some evaluation ones (the mode).

`explore` is a bool for the whole batch (the usual case: one robot, or every env in the same
mode; exactly the computation as before), or a bool tensor [B], one flag per row: then both
the sample and the mode are computed and each row takes its own.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

Explore = bool | Tensor


def draw(explore: Explore, sample: Callable[[], Tensor], mode: Callable[[], Tensor]) -> Tensor:
    """sample() where the row explores, mode() where it does not."""
    if isinstance(explore, bool):
        return sample() if explore else mode()
    sampled, moded = sample(), mode()
    rows = explore.reshape(-1, *([1] * (sampled.dim() - 1)))
    return torch.where(rows, sampled, moded)


def any_row(explore: Explore) -> bool:
    """Whether some row explores."""
    return explore if isinstance(explore, bool) else bool(explore.any())


def from_modes(modes: str | list[str] | tuple[str, ...], device: torch.device | str) -> Explore:
    """The explore flag(s) of a mode ("train" samples, "eval" does not) or one mode per row:
    a plain bool when every row has the same mode."""
    if isinstance(modes, str):
        modes = (modes,)
    for mode in modes:
        if mode not in ("train", "eval"):
            raise ValueError(f"mode must be 'train' or 'eval', got {mode!r}")
    if len(set(modes)) == 1:
        return modes[0] == "train"
    return torch.tensor([m == "train" for m in modes], dtype=torch.bool, device=device)
