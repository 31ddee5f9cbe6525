"""A replay table: whole labelled episodes, bounded in steps, evicted oldest first.

Each episode is stored under an integer key (the replay's sequence number). Evictable episodes
live in a ring of `capacity` rows (RingColumns); when a new one does not fit, the oldest
evictable episodes leave (FIFO) until it does. Pinned episodes (expert demonstrations) live
apart (GrowColumns), are never evicted and do not count against the capacity. A "step" here
is one row: an observation and the action taken after it.
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Mapping

import numpy as np

from myoe_agent.core.data.episode import Episode, length
from myoe_agent.core.replay.columns import GrowColumns, Layout, RingColumns


@dataclasses.dataclass(frozen=True)
class StoredEpisode:
    key: int
    length: int
    pinned: bool
    start: int  # first row in its columns (ring position, or row of the pinned columns)


@dataclasses.dataclass(frozen=True)
class TableIndex:
    """The table's episodes as arrays, in insertion order, for vectorised sampling."""

    keys: np.ndarray  # int64 [N]
    lengths: np.ndarray  # int64 [N]
    starts: np.ndarray  # int64 [N]
    pinned: np.ndarray  # bool [N]

    def pinned_subset(self) -> TableIndex:
        """The pinned (expert) episodes only."""
        keep = self.pinned
        return TableIndex(self.keys[keep], self.lengths[keep], self.starts[keep],
                          self.pinned[keep])


class Table:
    """Episodes of one table, with FIFO eviction of whole evictable episodes."""

    def __init__(self, name: str, layout: Layout, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"table {name!r}: capacity must be at least 1 step, got {capacity}")
        self.name = name
        self.layout = dict(layout)
        self.capacity = int(capacity)
        self.ring = RingColumns(self.layout, self.capacity)
        self.pinned_columns = GrowColumns(self.layout)
        self._episodes: dict[int, StoredEpisode] = {}
        self._fifo: collections.deque[int] = collections.deque()
        self._steps = 0
        self._index: TableIndex | None = None

    def __contains__(self, key: int) -> bool:
        return key in self._episodes

    def __len__(self) -> int:
        return len(self._episodes)

    @property
    def num_steps(self) -> int:
        return self._steps

    @property
    def num_pinned(self) -> int:
        return len(self._episodes) - len(self._fifo)

    def keys(self) -> list[int]:
        """Keys of the stored episodes in insertion order."""
        return list(self._episodes)

    def add(self, key: int, episode: Mapping[str, np.ndarray], pinned: bool = False) -> list[int]:
        """Store an episode; returns the keys of the episodes evicted to make room."""
        if key in self._episodes:
            raise ValueError(f"table {self.name!r} already holds episode {key}")
        missing = set(self.layout) - set(episode)
        if missing:
            raise ValueError(f"table {self.name!r}: episode lacks columns {sorted(missing)}")
        steps = length(episode)
        evicted: list[int] = []
        if pinned:
            start = self.pinned_columns.write(episode)
        else:
            if steps > self.capacity:
                raise ValueError(f"an episode of {steps} steps exceeds the capacity of table "
                                 f"{self.name!r} ({self.capacity} steps)")
            while not self.ring.fits(steps):
                evicted.append(self._evict_oldest())
            start = self.ring.write(episode)
            self._fifo.append(key)
        self._episodes[key] = StoredEpisode(key, steps, pinned, start)
        self._steps += steps
        self._index = None
        return evicted

    def _evict_oldest(self) -> int:
        key = self._fifo.popleft()
        record = self._episodes.pop(key)
        self.ring.free(record.length)
        self._steps -= record.length
        return key

    def columns_of(self, pinned: bool) -> RingColumns | GrowColumns:
        return self.pinned_columns if pinned else self.ring

    def index(self) -> TableIndex:
        """The episodes as arrays (cached until the table changes)."""
        if self._index is None:
            records = list(self._episodes.values())
            self._index = TableIndex(
                keys=np.array([r.key for r in records], np.int64),
                lengths=np.array([r.length for r in records], np.int64),
                starts=np.array([r.start for r in records], np.int64),
                pinned=np.array([r.pinned for r in records], bool))
        return self._index

    def episode(self, key: int) -> Episode:
        """A copy of one stored episode's columns."""
        record = self._episodes[key]
        rows = record.start + np.arange(record.length)
        columns = self.columns_of(record.pinned)
        return {name: columns.take(name, rows) for name in self.layout}

    @property
    def nbytes(self) -> int:
        """Bytes allocated for the columns (pages are touched only as rows are written)."""
        return self.ring.nbytes + self.pinned_columns.nbytes
