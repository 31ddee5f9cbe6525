"""The replay: tables of labelled episodes, uniform sequence sampling, a samples-per-insert rate
limiter and a directory that keeps every acknowledged episode (no ROS here).

server.ReplayService is what the replay_server node wraps; the other modules are its parts:
config (its settings), chunks (incoming chunk checks and buffers), table + columns (storage in
memory), sampler,
rate_limiter, storage (the directory), demos (expert episode files), errors.
"""

from myoe_agent.core.replay.chunks import Chunk
from myoe_agent.core.replay.config import ReplayConfig
from myoe_agent.core.replay.errors import (
    ChunkError,
    CorruptFileError,
    DirectoryError,
    ReplayError,
    StorageError,
)
from myoe_agent.core.replay.server import (
    STAT_KEYS,
    InsertResult,
    ReplayService,
    SampleResult,
)

__all__ = ["Chunk", "ChunkError", "CorruptFileError", "DirectoryError", "InsertResult",
    "ReplayConfig", "ReplayError", "ReplayService", "STAT_KEYS", "SampleResult",
    "StorageError"]
