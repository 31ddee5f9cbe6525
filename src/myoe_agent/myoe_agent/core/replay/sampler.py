"""Uniform sampling of fixed-length sequences from a table, gathered with numpy fancy indexing.

Every valid start position of every episode is equally likely: an episode of L rows offers
L - T + 1 starts for sequences of T rows. An episode shorter than T offers one start (its
first row) and is padded: rows past its end are zeros and the `valid` column is False there.
The learner masks its losses with `valid` (real robots have 10-step demonstrations, so
excluding short episodes would drop them).

A batch holds every column as [B, T, ...] (observations, action, reward, flags and the labels
is_expert, has_succeeded, rho) plus `valid` [B, T] bool.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from myoe_agent.core.replay.table import Table

VALID_KEY = "valid"


@dataclasses.dataclass(frozen=True)
class Sequences:
    """A sampled batch and where each sequence came from."""

    columns: dict[str, np.ndarray]  # [B, T, ...] per column, plus "valid"
    keys: np.ndarray  # int64 [B]: episode key of each sequence
    offsets: np.ndarray  # int64 [B]: first row of each sequence within its episode


def choose_starts(lengths: np.ndarray, sequence_length: int, batch_size: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(episode index, start offset) of `batch_size` sequences, uniform over valid starts."""
    counts = np.maximum(lengths - sequence_length + 1, 1)
    ends = np.cumsum(counts)
    draws = rng.integers(0, ends[-1], size=batch_size)
    episode = np.searchsorted(ends, draws, side="right")
    offset = draws - (ends[episode] - counts[episode])
    return episode, offset


def sample_sequences(table: Table, batch_size: int, sequence_length: int,
                     rng: np.random.Generator, pinned_only: bool = False) -> Sequences:
    """A batch of `batch_size` sequences of `sequence_length` rows from a non-empty table (or
    from its pinned, expert, episodes only)."""
    if batch_size < 1 or sequence_length < 1:
        raise ValueError(f"batch_size and sequence_length must be positive, got {batch_size} "
                         f"and {sequence_length}")
    index = table.index()
    if pinned_only:
        index = index.pinned_subset()
    if not len(index.keys):
        raise ValueError(f"table {table.name!r} is empty"
                         f"{' of pinned episodes' if pinned_only else ''}")
    episode, offset = choose_starts(index.lengths, sequence_length, batch_size, rng)
    time = offset[:, None] + np.arange(sequence_length)[None, :]  # [B, T] row in episode
    lengths = index.lengths[episode][:, None]
    valid = time < lengths
    rows = index.starts[episode][:, None] + np.minimum(time, lengths - 1)
    pinned = index.pinned[episode]
    columns = {key: _gather(table, key, rows, pinned) for key in table.layout}
    if not valid.all():
        for array in columns.values():
            array[~valid] = 0
    columns[VALID_KEY] = valid
    return Sequences(columns, index.keys[episode], offset)


def _gather(table: Table, key: str, rows: np.ndarray, pinned: np.ndarray) -> np.ndarray:
    """One column's rows [B, T] from the ring and the pinned columns (two fancy-index reads)."""
    if not pinned.any():
        return table.ring.take(key, rows)
    if pinned.all():
        return table.pinned_columns.take(key, rows)
    shape, dtype = table.layout[key]
    out = np.empty(rows.shape + tuple(shape), dtype)
    out[pinned] = table.pinned_columns.take(key, rows[pinned])
    out[~pinned] = table.ring.take(key, rows[~pinned])
    return out
