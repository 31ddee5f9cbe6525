"""Random batches in the replay batch format ([B, T, ...] columns incl. labels), for tests and
benchmarks that need the shapes and dtypes of real data but not its meaning."""

from __future__ import annotations

import numpy as np

from myoe_agent.core.data.episode import Episode
from myoe_robot_interface.spec import RobotSpec


def random_batch(spec: RobotSpec, batch: int, length: int, seed: int = 0,
                 expert_fraction: float = 0.3) -> Episode:
    """Random observations and actions within bounds, one episode start per row (at t = 0 and
    sometimes mid-row), sparse rewards, expert rows, and rho in [-1, 1]."""
    rng = np.random.default_rng(seed)
    out: Episode = {}
    for key, shape in spec.observation_shapes().items():
        if key.startswith("image/"):
            out[key] = rng.integers(0, 256, (batch, length) + shape, dtype=np.uint8)
        else:
            out[key] = rng.normal(size=(batch, length) + shape).astype(np.float32)
    low, high = np.asarray(spec.action_low), np.asarray(spec.action_high)
    out["action"] = rng.uniform(low, high, (batch, length, spec.action_dim)).astype(np.float32)
    out["reward"] = (rng.uniform(size=(batch, length)) < 0.1).astype(np.float32)
    out["success"] = out["reward"] > 0
    first = np.zeros((batch, length), bool)
    first[:, 0] = True
    if length > 2:
        first[rng.uniform(size=batch) < 0.5, rng.integers(1, length)] = True
    out["is_first"] = first
    out["is_last"] = np.roll(first, -1, 1)  # the row before each episode start
    out["is_last"][:, -1] = False
    out["is_terminal"] = np.zeros((batch, length), bool)
    out["is_expert"] = np.repeat(rng.uniform(size=(batch, 1)) < expert_fraction, length, 1)
    out["has_succeeded"] = np.logical_or.accumulate(out["success"], 1)
    out["rho"] = rng.uniform(-1, 1, (batch, length)).astype(np.float32)
    return out


def random_observation(spec: RobotSpec, batch: int = 2, seed: int = 0,
                       first: bool = True) -> dict[str, np.ndarray]:
    """A batch of random observations for Agent.act (images as uint8, is_first set)."""
    rng = np.random.default_rng(seed)
    obs = {k: rng.normal(size=(batch,) + s).astype(np.float32)
           for k, s in spec.observation_shapes().items() if not k.startswith("image/")}
    for key in spec.image_keys:
        obs[key] = rng.integers(0, 256, (batch, spec.image_height, spec.image_width, 3),
                                dtype=np.uint8)
    obs["is_first"] = np.full(batch, first)
    return obs
