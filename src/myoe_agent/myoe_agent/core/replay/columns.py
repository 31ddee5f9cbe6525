"""Row storage of a replay table: one preallocated numpy array per column.

Two layouts share one interface (`write`, `take`, `nbytes`):

- RingColumns: a fixed ring of `capacity` rows. Episodes are written contiguously (modulo the
  ring) at the head; the table frees the oldest rows first (FIFO), so the used rows are always
  one contiguous run [tail, head). Gathering uses row indices modulo the capacity.
- GrowColumns: append-only rows that double in size when full, for episodes that are never
  evicted (expert demonstrations).

Arrays are made with np.zeros, whose pages the OS maps lazily: a 5e5-row image ring costs
memory only as it fills.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

Layout = Mapping[str, tuple[tuple[int, ...], np.dtype]]  # column -> (row shape, dtype)


def row_bytes(layout: Layout) -> int:
    """Bytes one row takes in every column together."""
    return sum(int(np.prod(shape, dtype=np.int64)) * np.dtype(dtype).itemsize
               for shape, dtype in layout.values())


class RingColumns:
    """A ring of `capacity` rows per column; the owner frees rows oldest first."""

    def __init__(self, layout: Layout, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"a ring needs a capacity of at least 1 row, got {capacity}")
        self.layout = dict(layout)
        self.capacity = int(capacity)
        self.arrays = {key: np.zeros((self.capacity,) + shape, dtype)
                       for key, (shape, dtype) in self.layout.items()}
        self.head = 0  # next row to write
        self.used = 0  # rows in use, ending at head

    def free(self, rows: int) -> None:
        """Release the `rows` oldest rows."""
        if not 0 <= rows <= self.used:
            raise ValueError(f"cannot free {rows} rows of {self.used} in use")
        self.used -= rows

    def fits(self, rows: int) -> bool:
        return self.used + rows <= self.capacity

    def write(self, episode: Mapping[str, np.ndarray]) -> int:
        """Copy an episode's rows in at the head; returns its first row (ring position)."""
        steps = len(episode["reward"])
        if not self.fits(steps):
            raise ValueError(f"{steps} rows do not fit: {self.used} of {self.capacity} in use")
        start = self.head
        first = min(steps, self.capacity - start)
        for key, array in self.arrays.items():
            array[start:start + first] = episode[key][:first]
            if first < steps:
                array[:steps - first] = episode[key][first:]
        self.head = (start + steps) % self.capacity
        self.used += steps
        return start

    def take(self, key: str, rows: np.ndarray) -> np.ndarray:
        """Rows of one column by (unwrapped) row index, any index shape."""
        return self.arrays[key][rows % self.capacity]

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.arrays.values())


class GrowColumns:
    """Append-only rows per column that grow by doubling."""

    def __init__(self, layout: Layout, initial_rows: int = 256) -> None:
        self.layout = dict(layout)
        self.size = 0
        self.arrays = {key: np.zeros((max(1, initial_rows),) + shape, dtype)
                       for key, (shape, dtype) in self.layout.items()}

    def write(self, episode: Mapping[str, np.ndarray]) -> int:
        """Append an episode's rows; returns its first row."""
        steps = len(episode["reward"])
        allocated = len(next(iter(self.arrays.values())))
        if self.size + steps > allocated:
            grown = max(2 * allocated, self.size + steps)
            for key, array in self.arrays.items():
                bigger = np.zeros((grown,) + array.shape[1:], array.dtype)
                bigger[:self.size] = array[:self.size]
                self.arrays[key] = bigger
        start = self.size
        for key, array in self.arrays.items():
            array[start:start + steps] = episode[key]
        self.size += steps
        return start

    def take(self, key: str, rows: np.ndarray) -> np.ndarray:
        return self.arrays[key][rows]

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.arrays.values())
