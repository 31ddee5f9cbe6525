"""The contract of an in-process simulator and of a scripted expert, without ROS.

The sim bridge serves any `SimEnv` as the robot interface; benchmarks and core tests drive the
same object directly. Observations are dicts with the keys that this package's
`conversions.make_observation` takes:

  state: float32 [D] | None       images: {camera: uint8 [H, W, 3], upright}
  goal: float32 [G] | None        reward: float (0.0 on reset)
  success: bool (this step, not latched)
  is_first: bool                  is_last: bool (terminal or truncated)    is_terminal: bool
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from myoe_robot_interface.spec import IMAGE_PREFIX, RobotSpec

Obs = dict[str, Any]


class SimEnv(Protocol):
    """A simulator episode by episode; `step` after `is_last` is an error."""

    spec: RobotSpec

    def reset(self, seed: int | None = None) -> Obs:
        """Start an episode (a new goal); returns the first observation (is_first=True)."""

    def step(self, action: np.ndarray) -> Obs:
        """Apply one action (already within the spec's bounds) and return the next observation."""

    def close(self) -> None:
        """Release the simulator (renderers, threads)."""


class Expert(Protocol):
    """A scripted expert: maps observations of one SimEnv to actions within its bounds."""

    def reset(self, env: SimEnv) -> None:
        """Called after each env.reset, before the first act, with the env (for privileged
        state a scripted policy may read)."""

    def act(self, obs: Obs) -> np.ndarray:
        """The expert's action for this observation."""


def observation_row(obs: Obs) -> dict[str, Any]:
    """An observation dict as one row of episode columns (core.data.episode): state, image/<cam>,
    goal, reward and flags."""
    row = {k: obs[k] for k in ("reward", "success", "is_first", "is_last", "is_terminal")}
    if obs.get("state") is not None:
        row["state"] = obs["state"]
    if obs.get("goal") is not None:
        row["goal"] = obs["goal"]
    for name, image in (obs.get("images") or {}).items():
        row[IMAGE_PREFIX + name] = image
    return row
