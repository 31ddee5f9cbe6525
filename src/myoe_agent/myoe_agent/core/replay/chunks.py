"""Episode chunks as they arrive from actors: checks, and the buffer of unfinished episodes.

An actor sends an episode as chunks 0, 1, ..., the last with is_final. Each chunk must carry
exactly the columns of core/data/episode.py for the robot's spec (no label columns: the replay
labels episodes itself), with the spec's shapes and dtypes, finite values, and flags that fit
its place in the episode (is_first on row 0 of chunk 0 only; is_last and is_terminal only on
the last row of the final chunk). Chunks of one episode must come in order; a new chunk 0 for
an episode that is still open starts it over (the earlier chunks are abandoned).
"""

from __future__ import annotations

import dataclasses

from myoe_agent.core.data.episode import LABEL_KEYS, Episode, EpisodeError, concatenate, validate
from myoe_agent.core.replay.errors import ChunkError
from myoe_robot_interface.spec import RobotSpec

MODES = ("train", "eval")
EpisodeKey = tuple[str, int]  # (source, episode_id)


@dataclasses.dataclass(frozen=True)
class Chunk:
    """One EpisodeChunk message as plain data."""

    columns: Episode
    source: str
    episode_id: int
    chunk_index: int
    is_final: bool
    is_expert: bool = False
    mode: str = "train"

    @property
    def key(self) -> EpisodeKey:
        return (self.source, int(self.episode_id))

    @property
    def steps(self) -> int:
        return len(self.columns["reward"]) if "reward" in self.columns else 0


def validate_chunk(chunk: Chunk, spec: RobotSpec) -> None:
    """Raise ChunkError naming the first thing wrong with one chunk on its own."""
    if chunk.mode not in MODES:
        raise ChunkError(f"mode must be one of {MODES}, got {chunk.mode!r}")
    labels = sorted(set(chunk.columns) & set(LABEL_KEYS))
    if labels:
        raise ChunkError(f"chunk carries label columns {labels}; the replay server computes "
                         "labels itself")
    try:
        validate(chunk.columns, spec, complete=False)
    except EpisodeError as err:
        raise ChunkError(str(err)) from None
    first, last, terminal = (chunk.columns[k] for k in ("is_first", "is_last", "is_terminal"))
    if chunk.chunk_index == 0 and not first[0]:
        raise ChunkError("chunk 0 must start with is_first")
    if first[1:].any() or (chunk.chunk_index > 0 and first[0]):
        raise ChunkError("is_first may only be set on the first row of chunk 0")
    if last[:-1].any() or terminal[:-1].any():
        raise ChunkError("is_last/is_terminal may only be set on the last row of an episode")
    if chunk.is_final and not last[-1]:
        raise ChunkError("the final chunk must end with is_last")
    if not chunk.is_final and (last[-1] or terminal[-1]):
        raise ChunkError("a chunk that is not final may not carry is_last/is_terminal")


@dataclasses.dataclass
class OpenEpisode:
    """The chunks received so far of an episode that has not ended."""

    chunks: list[Episode]
    is_expert: bool

    @property
    def steps(self) -> int:
        return sum(len(c["reward"]) for c in self.chunks)


class ChunkAssembler:
    """Buffers chunks per (source, episode_id) and joins them when the final one arrives."""

    def __init__(self) -> None:
        self.open: dict[EpisodeKey, OpenEpisode] = {}

    def check_order(self, chunk: Chunk) -> bool:
        """Raise ChunkError if the chunk does not continue its episode; returns True when it is
        a chunk 0 that starts an already open episode over."""
        current = self.open.get(chunk.key)
        if chunk.chunk_index == 0:
            return current is not None
        expected = len(current.chunks) if current is not None else 0
        if chunk.chunk_index != expected:
            raise ChunkError(f"chunk {chunk.chunk_index} of episode {chunk.episode_id} from "
                             f"{chunk.source!r} is out of order: expected chunk {expected}")
        if chunk.is_expert != current.is_expert:
            raise ChunkError("is_expert changed within an episode")
        if set(chunk.columns) != set(current.chunks[0]):
            raise ChunkError("the chunks of one episode must carry the same columns")
        return False

    def add(self, chunk: Chunk) -> None:
        """Buffer a checked chunk that is not final."""
        if chunk.chunk_index == 0:
            self.open[chunk.key] = OpenEpisode([chunk.columns], chunk.is_expert)
        else:
            self.open[chunk.key].chunks.append(chunk.columns)

    def assemble(self, chunk: Chunk) -> Episode:
        """The whole episode ending with this checked final chunk (the buffer is kept until
        `close`, so a failed write can be retried)."""
        earlier = self.open[chunk.key].chunks if chunk.chunk_index > 0 else []
        return concatenate(earlier + [chunk.columns])

    def close(self, key: EpisodeKey) -> None:
        self.open.pop(key, None)

    def restore(self, key: EpisodeKey, chunks: list[Episode], is_expert: bool) -> None:
        """Reopen an episode from chunks found on disk after a restart."""
        self.open[key] = OpenEpisode(list(chunks), is_expert)
