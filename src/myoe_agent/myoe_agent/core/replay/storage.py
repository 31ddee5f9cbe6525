"""The replay's directory: every acknowledged episode and chunk is a file here before the ack.

Layout (one directory per run):

  spec.json                  the robot spec the files were written for (a server with another
                             spec refuses the directory)
  episodes/ep-<seq>-<tables>.safetensors
                             one labelled episode per file (core.data.episode_io: atomic write,
                             fsync, sha256). <seq> is the replay's 12-digit sequence number
                             (FIFO order); <tables> is "main", "positive" or "main-positive":
                             the tables holding it. An episode evicted from one table is
                             renamed; evicted from both, its file is deleted.
  pending/<id>/chunk-<index>.safetensors
                             the chunks of an episode that has not ended (a write-ahead copy):
                             a restarted server reopens the episode and the actor can go on.
                             Removed once the whole episode is stored.
  corrupt/                   files that failed to load, moved here with an error log
                             (on_corrupt="quarantine"), never silently skipped.

Expert demonstrations loaded from `demo_paths` are not copied here: they are loaded again at
every start. Leftover *.tmp files are writes that never completed (never acknowledged) and are
removed at start.
"""

from __future__ import annotations

import errno
import hashlib
import json
import logging
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from myoe_agent.core.data.episode import Episode, EpisodeError, column_shapes, validate
from myoe_agent.core.data.episode_io import EpisodeFileError, load_episode, save_episode
from myoe_agent.core.replay.errors import CorruptFileError, DirectoryError, StorageError
from myoe_robot_interface.spec import RobotSpec

TABLE_TAGS = {"main": ("main",), "positive": ("positive",), "main-positive": ("main", "positive")}
EPISODE_NAME = re.compile(r"^ep-(\d{12})-(main|positive|main-positive)\.safetensors$")
CHUNK_NAME = re.compile(r"^chunk-(\d{6})\.safetensors$")
ON_CORRUPT = ("quarantine", "fail")


@dataclass(frozen=True)
class StoredFile:
    """One episode file found at start."""

    seq: int
    tables: tuple[str, ...]
    episode: Episode
    metadata: dict[str, Any]


@dataclass(frozen=True)
class PendingFiles:
    """The chunks on disk of one episode that had not ended."""

    name: str
    source: str
    episode_id: int
    is_expert: bool
    chunks: list[Episode]


def tables_tag(tables: tuple[str, ...] | list[str] | set[str]) -> str:
    return "-".join(name for name in ("main", "positive") if name in tables)


def pending_name(source: str, episode_id: int) -> str:
    """Directory name of an open episode's chunks (sources are arbitrary strings)."""
    return hashlib.sha256(f"{source}\0{episode_id}".encode()).hexdigest()[:20]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


class ReplayStorage:
    """Reads and writes the replay directory for one robot spec."""

    def __init__(self, directory: str | os.PathLike, spec: RobotSpec,
                 on_corrupt: str = "quarantine", logger: Any = None) -> None:
        if on_corrupt not in ON_CORRUPT:
            raise ValueError(f"on_corrupt must be one of {ON_CORRUPT}, got {on_corrupt!r}")
        self.root = Path(directory).expanduser().resolve()
        self.spec = spec
        self.on_corrupt = on_corrupt
        self.log = logger or logging.getLogger(__name__)
        self.episodes_dir = self.root / "episodes"
        self.pending_dir = self.root / "pending"
        self.corrupt_dir = self.root / "corrupt"
        try:
            for path in (self.root, self.episodes_dir, self.pending_dir):
                path.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError) as err:
            raise DirectoryError(f"replay directory {self.root}: {err}") from None
        self._check_spec()
        self.corrupt_files = 0
        self.bytes_on_disk = sum(_size(p) for d in (self.episodes_dir, self.pending_dir)
                                 for p in d.rglob("*") if p.is_file())

    # --- spec ---------------------------------------------------------------------------------

    def _check_spec(self) -> None:
        path = self.root / "spec.json"
        if not path.exists():
            tmp = path.with_name("spec.json.tmp")
            tmp.write_text(self.spec.to_json() + "\n")
            os.replace(tmp, path)
            _fsync_dir(self.root)
            return
        try:
            stored = RobotSpec.from_dict(json.loads(path.read_text()))
        except (ValueError, TypeError) as err:
            raise DirectoryError(f"{path} is not a robot spec ({err})") from None
        if column_shapes(stored) != column_shapes(self.spec):
            raise DirectoryError(
                f"replay directory {self.root} holds episodes of {stored.robot}/{stored.task} "
                f"with columns {column_shapes(stored)}, but this server's robot "
                f"{self.spec.robot}/{self.spec.task} has {column_shapes(self.spec)}; use "
                "another directory")
        if (stored.robot, stored.task) != (self.spec.robot, self.spec.task):
            self.log.warning(f"replay directory {self.root} was written for "
                             f"{stored.robot}/{stored.task}, now serving "
                             f"{self.spec.robot}/{self.spec.task} (same columns)")

    # --- episodes -----------------------------------------------------------------------------

    def episode_path(self, seq: int, tables: tuple[str, ...]) -> Path:
        return self.episodes_dir / f"ep-{seq:012d}-{tables_tag(tables)}.safetensors"

    def episode_files(self) -> list[tuple[int, tuple[str, ...], Path]]:
        """(seq, tables, path) of every episode file, oldest first; removes stale *.tmp files
        and reports unexpected names as corrupt."""
        found = []
        for path in sorted(self.episodes_dir.iterdir()):
            if path.name.endswith(".tmp"):
                self.log.warning(f"removing {path.name}: a write that never completed (it was "
                                 "never acknowledged)")
                self.bytes_on_disk -= _size(path)
                path.unlink()
                continue
            match = EPISODE_NAME.match(path.name)
            if match is None:
                self.quarantine(path, "not an episode file name of the replay")
                continue
            found.append((int(match.group(1)), TABLE_TAGS[match.group(2)], path))
        return sorted(found)

    def load(self, seq: int, tables: tuple[str, ...], path: Path) -> StoredFile | None:
        """One episode file, checked against the spec; None (after quarantine) if corrupt."""
        try:
            episode, metadata = load_episode(path)
            validate(episode, self.spec, complete=True)
            missing = {"is_expert", "has_succeeded", "rho"} - set(episode)
            if missing:
                raise EpisodeError(f"labels {sorted(missing)} are missing")
        except (EpisodeFileError, EpisodeError) as err:
            self.quarantine(path, str(err))
            return None
        return StoredFile(seq, tables, episode, metadata)

    def scan(self) -> Iterator[StoredFile]:
        """Every readable episode file, oldest first (corrupt ones are quarantined)."""
        for seq, tables, path in self.episode_files():
            stored = self.load(seq, tables, path)
            if stored is not None:
                yield stored

    def write_episode(self, seq: int, tables: tuple[str, ...], episode: Episode,
                      metadata: dict[str, Any]) -> None:
        """Store one labelled episode durably; StorageError if the disk refuses."""
        path = self.episode_path(seq, tables)
        self._write(path, episode, metadata, f"episode {seq}")

    def retag(self, seq: int, old: tuple[str, ...], new: tuple[str, ...]) -> None:
        """An episode left a table: rename its file, or delete it when no table holds it."""
        path = self.episode_path(seq, old)
        try:
            if new:
                os.replace(path, self.episode_path(seq, new))
            else:
                self.bytes_on_disk -= _size(path)
                path.unlink()
            _fsync_dir(self.episodes_dir)
        except OSError as err:
            raise StorageError(f"cannot update {path.name} after an eviction: "
                               f"{err.strerror}") from None

    # --- pending chunks ----------------------------------------------------------------------

    def write_chunk(self, source: str, episode_id: int, chunk_index: int, columns: Episode,
                    is_expert: bool) -> None:
        """Write-ahead copy of one chunk of an open episode; StorageError if the disk refuses."""
        folder = self.pending_dir / pending_name(source, episode_id)
        try:
            if chunk_index == 0 and folder.exists():
                self.drop_pending(source, episode_id)
            if not folder.exists():
                folder.mkdir()
                _fsync_dir(self.pending_dir)
        except OSError as err:
            raise StorageError(f"cannot create {folder}: {err.strerror}") from None
        metadata = {"source": source, "episode_id": int(episode_id),
                    "chunk_index": int(chunk_index), "is_expert": bool(is_expert)}
        self._write(folder / f"chunk-{chunk_index:06d}.safetensors", columns, metadata,
                    f"chunk {chunk_index} of episode {episode_id} from {source!r}")

    def drop_pending(self, source: str, episode_id: int) -> None:
        """Remove the chunks of an episode that is now stored whole (or abandoned)."""
        folder = self.pending_dir / pending_name(source, episode_id)
        if folder.exists():
            self.bytes_on_disk -= sum(_size(p) for p in folder.iterdir())
            shutil.rmtree(folder, ignore_errors=True)

    def scan_pending(self) -> list[PendingFiles]:
        """The open episodes found on disk; an unreadable one is quarantined whole."""
        found = []
        for folder in sorted(p for p in self.pending_dir.iterdir() if p.is_dir()):
            if not any(folder.iterdir()):  # its first chunk was never written
                folder.rmdir()
                continue
            try:
                found.append(self._load_pending(folder))
            except CorruptFileError as err:
                self.quarantine(folder, str(err))
        return found

    def _load_pending(self, folder: Path) -> PendingFiles:
        for stale in folder.glob("*.tmp"):
            self.bytes_on_disk -= _size(stale)
            stale.unlink()
        files = sorted(folder.iterdir())
        if not files or any(CHUNK_NAME.match(p.name) is None for p in files):
            raise CorruptFileError(f"{folder.name}: unexpected files {[p.name for p in files]}")
        chunks, metas = [], []
        for expected, path in enumerate(files):
            try:
                columns, metadata = load_episode(path)
                validate(columns, self.spec, complete=False)
            except (EpisodeFileError, EpisodeError) as err:
                raise CorruptFileError(f"{path}: {err}") from None
            if metadata.get("chunk_index") != expected:
                raise CorruptFileError(f"{folder.name}: chunk {expected} is missing")
            chunks.append(columns)
            metas.append(metadata)
        first = metas[0]
        if pending_name(first.get("source", ""), first.get("episode_id", -1)) != folder.name:
            raise CorruptFileError(f"{folder.name}: metadata names another episode")
        return PendingFiles(folder.name, first["source"], int(first["episode_id"]),
                            bool(first.get("is_expert", False)), chunks)

    # --- shared ------------------------------------------------------------------------------

    def _write(self, path: Path, columns: Episode, metadata: dict[str, Any], what: str) -> None:
        try:
            save_episode(path, columns, metadata)
        except OSError as err:
            tmp = path.with_name(path.name + ".tmp")
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            reason = "disk full" if err.errno == errno.ENOSPC else (err.strerror or str(err))
            raise StorageError(err.errno, f"cannot store {what} in {self.root}: {reason}; "
                                          "it was not acknowledged") from None
        self.bytes_on_disk += _size(path)

    def quarantine(self, path: Path, reason: str) -> None:
        """Move a file that failed to load to corrupt/ (or raise, with on_corrupt="fail")."""
        self.corrupt_files += 1
        if self.on_corrupt == "fail":
            raise CorruptFileError(f"corrupt replay file {path}: {reason}")
        self.corrupt_dir.mkdir(exist_ok=True)
        target = self.corrupt_dir / path.name
        suffix = 1
        while target.exists():
            target = self.corrupt_dir / f"{path.name}.{suffix}"
            suffix += 1
        self.bytes_on_disk -= _size(path) if path.is_file() else sum(
            _size(p) for p in path.rglob("*") if p.is_file())
        shutil.move(str(path), str(target))
        self.log.error(f"corrupt replay file {path.name}: {reason}; moved to {target} "
                       "(its data is not served)")
