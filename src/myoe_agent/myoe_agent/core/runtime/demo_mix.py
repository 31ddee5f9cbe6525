"""Demo sequences in every main batch (the demo bootstrap's oversampling, runtime.demo_fraction).

With five demos among tens of thousands of the agent's own steps, a uniform main batch holds
almost no expert rows, and the expert term (eq. 13c) and the world model's picture of the
expert's states fade. MoDem keeps a fixed share of every batch from the demonstrations; here the
first `demo_rows` sequences of a main batch are replaced by sequences sampled from the demos.
The batch keeps its size, so the replay's ratio counts it as before.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def demo_rows(batch_size: int, fraction: float) -> int:
    """How many of a batch's sequences come from the demos: round(B x fraction), at least one
    when the fraction is positive, never the whole batch."""
    if fraction <= 0.0:
        return 0
    return int(min(max(round(batch_size * fraction), 1), batch_size - 1))


def mix_demos(batch: Mapping[str, np.ndarray],
              demos: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """`batch` with its first len(demos) sequences replaced by the demo sequences; every column
    of the batch must be in `demos` with the same row shape."""
    out: dict[str, np.ndarray] = {}
    for key, value in batch.items():
        value = np.asarray(value)
        if key not in demos:
            raise ValueError(f"the demo batch lacks column {key!r}")
        other = np.asarray(demos[key])
        k = len(other)
        if other.shape[1:] != value.shape[1:] or k >= len(value):
            raise ValueError(f"demo column {key!r} has shape {other.shape}; it must fit the "
                             f"main batch's {value.shape} with fewer sequences")
        mixed = value.copy()
        mixed[:k] = other.astype(value.dtype, copy=False)
        out[key] = mixed
    return out
