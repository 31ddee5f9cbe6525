"""What can go wrong in the replay: refused chunks, storage failures, unusable directories."""

from __future__ import annotations


class ReplayError(Exception):
    """Base class of the replay's errors."""


class ChunkError(ReplayError, ValueError):
    """An episode chunk is malformed (columns, shapes, dtypes, NaN, flags) or out of order."""


class StorageError(ReplayError, OSError):
    """Writing to the replay directory failed (disk full, I/O error, permissions); nothing was
    acknowledged and the in-memory contents are unchanged."""


class CorruptFileError(ReplayError, IOError):
    """A stored episode file is unreadable or does not match the robot's spec."""


class DirectoryError(ReplayError, ValueError):
    """The replay directory cannot be used (another robot's spec, or a file in the way)."""
