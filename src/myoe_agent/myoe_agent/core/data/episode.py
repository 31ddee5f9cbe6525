"""The episode format shared by the actor, the replay server, the demo converter and the learner.

An episode is a dict of numpy arrays ("columns"), all with the same length T along axis 0:

  state        [T, D]     float32   state vector (when the robot has one)
  image/<cam>  [T, H, W, 3] uint8   camera images, upright
  goal         [T, G]     float32   goal vector (when the task has one)
  action       [T, A]     float32   action taken after observation t (zeros on the last row),
                                    as the policy drew it: the robot received it clipped to
                                    its bounds (a demo's is what the robot received)
  reward       [T]        float32   reward received on arriving at observation t (0 at t = 0)
  success      [T]        bool      the task's success signal at t (not latched)
  is_first     [T]        bool      True at t = 0 only
  is_last      [T]        bool      True at t = T-1 only, for a complete episode
  is_terminal  [T]        bool      True where the episode ended in a terminal state

Labelling a finished episode (core.data.labels) adds:

  is_expert     [T] bool     the episode is a demonstration
  has_succeeded [T] bool     success latched from its first occurrence
  rho           [T] float32  preference label in [-1, 1] (paper: m_t = clip(sign(rho), 0, 1))
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from myoe_robot_interface.spec import IMAGE_PREFIX, RobotSpec

Episode = dict[str, np.ndarray]

FLAG_KEYS = ("success", "is_first", "is_last", "is_terminal")
LABEL_KEYS = ("is_expert", "has_succeeded", "rho")
DTYPES = {
    "state": np.float32,
    "goal": np.float32,
    "action": np.float32,
    "reward": np.float32,
    "success": np.bool_,
    "is_first": np.bool_,
    "is_last": np.bool_,
    "is_terminal": np.bool_,
    "is_expert": np.bool_,
    "has_succeeded": np.bool_,
    "rho": np.float32,
}


class EpisodeError(ValueError):
    """An episode does not match the format above or the robot's spec."""


def column_shapes(spec: RobotSpec) -> dict[str, tuple[int, ...]]:
    """Per-row shape of every column an unlabelled episode of this robot carries."""
    shapes = dict(spec.observation_shapes())
    shapes["action"] = (spec.action_dim,)
    for key in ("reward",) + FLAG_KEYS:
        shapes[key] = ()
    return shapes


def column_dtype(key: str) -> np.dtype:
    return np.dtype(np.uint8 if key.startswith(IMAGE_PREFIX) else DTYPES[key])


def length(episode: Mapping[str, np.ndarray]) -> int:
    return len(episode["reward"])


def validate(episode: Mapping[str, np.ndarray], spec: RobotSpec, complete: bool = True) -> None:
    """Raise EpisodeError naming the first problem: missing or extra column, shape, dtype,
    non-finite values, or flags that do not mark one whole episode (when `complete`)."""
    shapes = column_shapes(spec)
    allowed = set(shapes) | set(LABEL_KEYS)
    missing = sorted(set(shapes) - set(episode))
    if missing:
        raise EpisodeError(f"episode lacks columns {missing}")
    extra = sorted(set(episode) - allowed)
    if extra:
        raise EpisodeError(f"episode has unknown columns {extra}")
    steps = length(episode)
    if steps < 1:
        raise EpisodeError("episode is empty")
    for key, value in episode.items():
        row = shapes.get(key, ())
        if value.shape != (steps,) + row:
            raise EpisodeError(
                f"column {key!r} has shape {value.shape}, expected {(steps,) + row}")
        if value.dtype != column_dtype(key):
            raise EpisodeError(f"column {key!r} has dtype {value.dtype}, "
                               f"expected {column_dtype(key)}")
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            raise EpisodeError(f"column {key!r} has NaN or inf values")
    if complete:
        first, last = episode["is_first"], episode["is_last"]
        if not first[0] or first[1:].any():
            raise EpisodeError("is_first must be set on the first step only")
        if not last[-1] or last[:-1].any():
            raise EpisodeError("is_last must be set on the last step only")
        if episode["is_terminal"][:-1].any():
            raise EpisodeError("is_terminal may only be set on the last step")


def concatenate(chunks: list[Mapping[str, np.ndarray]]) -> Episode:
    """Join consecutive chunks of one episode along time."""
    if not chunks:
        raise EpisodeError("no chunks to join")
    keys = set(chunks[0])
    for chunk in chunks[1:]:
        if set(chunk) != keys:
            raise EpisodeError("chunks of one episode must carry the same columns")
    return {key: np.concatenate([c[key] for c in chunks], axis=0) for key in sorted(keys)}


def num_steps(episode: Mapping[str, np.ndarray]) -> int:
    """Number of actions in an episode (its observations minus the first)."""
    return length(episode) - 1
