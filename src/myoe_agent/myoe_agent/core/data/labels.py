"""Preference labels of a finished episode: the signed label rho_t and the mask m_t.

The paper's mask m_t (eq. 3-4: F_p,KL and F_dist are multiplied by it) is 1 where step t belongs
to a successful trajectory. The reference implementation computes a signed label rho_t per
episode and derives the mask as m_t = clip(sign(rho_t), 0, 1); this module does the same
(myoe-method.md, "Preference labels"). With T rows, s_t the task's success signal and

  succeeded = any(s_t)                          (has_succeeded latches s_t)
  c         = 1 for an expert episode, else 0   (see LabelConfig.expert_needs_success)

the procedure is

  M_T = c,   M_t = max(disc * M_{t+1}, s_t), set to 0 where below thr        t = T-1 .. 1
  rho_t = clip(c + M_t, 0, 1) - (1 - succeeded) (1 - c) fail^(T-1-t)
  rho_0 = 0,  rho clipped to [-1, 1].

So steps that lead to a success (within about ln(thr)/ln(disc) steps) get a positive label
that decays with the distance to the success, steps after the last success of a successful
episode get 0, every step of an expert episode gets 1, and every step of a failed episode gets
a negative label that grows towards its end (the reference's contrastive term pushes the
preference states away there).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from myoe_agent.core.data.episode import Episode, length
from myoe_robot_interface.settings import setting


@dataclasses.dataclass(frozen=True)
class LabelConfig:
    """Constants of the labelling procedure (reference defaults: disc 0.999, thr 1e-3, fail
    0.97; the reference's per-suite overlays use e.g. 0.998/0.98 for 250-step Meta-World)."""

    discount: float = setting(0.999, "rho decay per step before a success", low=0.0,
                              high=1.0)
    threshold: float = setting(1e-3, "positive labels below this are 0", low=0.0, high=1.0)
    failure_decay: float = setting(0.97, "failed episodes: rho_t = -decay^(T-1-t)", low=0.0,
                                   high=1.0)
    # The reference multiplies the expert flag by the episode's success, so a failed expert
    # episode is labelled like any failed one. The paper treats demonstrations as successful
    # trajectories; the default follows it (and myoe-method.md: "expert episodes always can").
    expert_needs_success: bool = setting(False, "true: a failed expert episode is labelled "
                                         "failed (reference)")

    def __post_init__(self) -> None:
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"label discount must be in (0, 1], got {self.discount}")
        if not 0.0 <= self.threshold < 1.0:
            raise ValueError(f"label threshold must be in [0, 1), got {self.threshold}")
        if not 0.0 < self.failure_decay <= 1.0:
            raise ValueError(f"failure_decay must be in (0, 1], got {self.failure_decay}")


def latch_success(success: np.ndarray) -> np.ndarray:
    """has_succeeded_t: True from the first step with success on."""
    return np.logical_or.accumulate(np.asarray(success, bool))


def imitable(success: np.ndarray, is_expert: bool, config: LabelConfig) -> bool:
    """Whether the episode's own steps may be imitated (c = 1 in the module docstring)."""
    succeeded = bool(np.any(success))
    return bool(is_expert) and (succeeded or not config.expert_needs_success)


def preference_labels(success: np.ndarray, is_expert: bool,
                      config: LabelConfig = LabelConfig()) -> np.ndarray:
    """rho_t in [-1, 1] for one finished episode, from its per-step success signal."""
    success = np.asarray(success, bool)
    if success.ndim != 1 or success.size == 0:
        raise ValueError(f"success must be a non-empty 1-d array, got shape {success.shape}")
    steps = success.size
    carry = 1.0 if imitable(success, is_expert, config) else 0.0
    seed = carry
    positive = np.zeros(steps, np.float64)
    for t in range(steps - 1, 0, -1):  # backward discounted recursion (reference procedure)
        carry = max(config.discount * carry, float(success[t]))
        if carry < config.threshold:
            carry = 0.0
        positive[t] = carry
    positive = np.clip(seed + positive, 0.0, 1.0)
    succeeded = bool(success.any())
    failure = config.failure_decay ** np.arange(steps - 1, -1, -1, dtype=np.float64)
    negative = failure * (1.0 - float(succeeded)) * (1.0 - seed)
    rho = positive - negative
    rho[0] = 0.0
    return np.clip(rho, -1.0, 1.0).astype(np.float32)


def preference_mask(rho: np.ndarray) -> np.ndarray:
    """The paper's binary mask m_t = clip(sign(rho_t), 0, 1) (eq. 3-4)."""
    return np.clip(np.sign(rho), 0.0, 1.0).astype(np.float32)


def label_episode(episode: Episode, is_expert: bool,
                  config: LabelConfig = LabelConfig()) -> Episode:
    """A copy of a complete episode with is_expert, has_succeeded and rho added."""
    steps = length(episode)
    labelled = dict(episode)
    labelled["is_expert"] = np.full(steps, bool(is_expert), np.bool_)
    labelled["has_succeeded"] = latch_success(episode["success"])
    labelled["rho"] = preference_labels(episode["success"], is_expert, config)
    return labelled


def is_positive(episode: Episode) -> bool:
    """Whether a labelled episode belongs in the positive table (successful or expert)."""
    return bool(episode["has_succeeded"][-1] or episode["is_expert"][-1])
