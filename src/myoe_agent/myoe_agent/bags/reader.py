"""Read a bag's messages in storage order, tolerating damage: a rosbag2 folder (its
metadata.yaml lists the files; storage mcap or sqlite3), a folder of .mcap files without
metadata, or one .mcap file.

MCAP files are walked record by record (mcap_check.scan), so a file that lost its end (a
recorder killed mid-write) still yields every message before the damage, and every CRC the
file carries is checked: a damaged chunk's messages are dropped, never passed on. What was
damaged is in `checks` (per file: problems with byte offsets, lost log-time ranges).
sqlite3 files are read through rosbags. Messages decode with the bag's own schemas."""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from rosbags.typesys.store import Typestore

from myoe_agent.bags import metadata as md
from myoe_agent.bags.errors import BagError
from myoe_agent.bags.mcap_check import END, FileCheck, scan
from myoe_agent.bags.typestore import default_typestore, store_from_schemas
from myoe_agent.bags.writer import STAGING


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One message as stored: topic, type, log time (ns), CDR bytes, and where it came from."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes
    file: str
    schema_key: tuple[str, str]


@functools.lru_cache(maxsize=64)
def _store(name: str, encoding: str, text: str) -> Typestore:
    """The typestore of one schema; bags of one robot repeat theirs, so it is built once."""
    return store_from_schemas([(name, encoding, text)])


def installed_typestore(msgtype: str) -> Typestore:
    """For a bag that carries no definition of msgtype: this build's (Jazzy's standard types
    and the project's); BagError if it does not know the type either."""
    from rosbags.typesys import Stores, get_typestore

    try:
        store = default_typestore()
    except BagError:  # no ament index (a plain Python install): the standard types only
        store = get_typestore(Stores.ROS2_JAZZY)
    if msgtype not in store.fielddefs:
        raise BagError(f"message type {msgtype!r}: the bag carries no definition and this "
                       f"build does not know it")
    return store


def _natural_key(path: Path) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name))


class BagReader:
    """Opens a bag (folder or .mcap file) and streams its messages; see the module docstring."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.metadata: dict[str, Any] | None = None
        self.problems: list[str] = []
        if not self.path.exists():
            raise BagError(f"bag {self.path} does not exist")
        if self.path.is_file():
            if self.path.suffix != ".mcap":
                raise BagError(f"{self.path}: give a .mcap file or a rosbag2 folder (storage "
                               f"mcap or sqlite3, with its metadata.yaml)")
            self.files = [self.path]
        elif (self.path / "metadata.yaml").exists():
            self.metadata = md.read_metadata(self.path)
            self.files = self._listed_files(self.metadata)
        else:
            self.files = sorted(self.path.glob("*.mcap"), key=_natural_key)
            if not self.files:
                raise BagError(f"{self.path} has neither metadata.yaml nor .mcap files")
        self.unfinished = sorted((self.path / STAGING).glob("*/*.mcap")) \
            if self.path.is_dir() else []
        for path in self.unfinished:
            self.problems.append(f"{path.relative_to(self.path)}: an episode file the recorder "
                                 f"never finished (it stopped or crashed); not read")
        self._stores: dict[tuple[str, str], Typestore] = {}
        self.checks: dict[str, FileCheck] = {}

    @property
    def storage(self) -> str:
        return str((self.metadata or {}).get("storage_identifier") or "mcap")

    @property
    def damage(self) -> list[str]:
        """Every problem the integrity checks found, each naming its file and byte offset."""
        return [p for check in self.checks.values() for p in check.problems]

    def _listed_files(self, info: dict[str, Any]) -> list[Path]:
        storage = info.get("storage_identifier")
        if storage not in ("mcap", "sqlite3"):
            raise BagError(f"{self.path}: storage {storage!r} is not supported (mcap, sqlite3)")
        if info.get("compression_mode"):
            raise BagError(f"{self.path}: rosbag2 {info['compression_mode']} compression is not "
                           f"supported (MCAP chunk compression is)")
        files = [self.path / Path(p).name for p in info.get("relative_file_paths", [])]
        missing = [f.name for f in files if not f.exists()]
        if missing:
            raise BagError(f"{self.path}: metadata.yaml lists files that are missing: {missing}")
        return files

    @property
    def custom_data(self) -> dict[str, str]:
        return dict((self.metadata or {}).get("custom_data") or {})

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type as metadata.yaml lists them (empty without metadata)."""
        return {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
                for t in (self.metadata or {}).get("topics_with_message_count", [])}

    def messages(self) -> Iterator[BagMessage]:
        """Every intact message of every file, in file order and storage order within a file
        (which need not be log-time order)."""
        if self.storage == "sqlite3":
            yield from self._sqlite_messages()
            return
        for path in self.files:
            check = self.checks[path.name] = FileCheck(path.name)
            for schemas, channels, record in scan(path, check):
                channel = channels.get(record.channel_id)
                schema = schemas.get(channel.schema_id) if channel else None
                if channel is None:
                    check.problems.append(f"{path.name}: a message on channel "
                                          f"{record.channel_id}, which the file never defines")
                    check.lose(record.log_time, record.log_time)
                    continue
                key = (schema.name, schema.data.decode(errors="replace")) if schema else ("", "")
                if schema is not None:
                    self._remember(schema.name, schema.encoding, key)
                yield BagMessage(channel.topic, key[0], record.log_time, record.data,
                                 path.name, key)

    def _sqlite_messages(self) -> Iterator[BagMessage]:
        """A sqlite3 bag through rosbags (sqlite checks its own pages; errors are per file)."""
        import sqlite3

        from rosbags.rosbag2 import Reader
        from rosbags.rosbag2.errors import ReaderError

        name = self.files[0].name if self.files else self.path.name
        check = self.checks[name] = FileCheck(name)
        last = 0
        try:
            with Reader(self.path) as reader:
                for connection, log_time, data in reader.messages():
                    msgdef = connection.msgdef
                    encoding = "ros2idl" if str(msgdef.format).upper().endswith("IDL") \
                        else "ros2msg"
                    key = (connection.msgtype, msgdef.data or "")
                    if msgdef.data:
                        self._remember(connection.msgtype, encoding, key)
                    elif key not in self._stores:  # bags before Iron store no definitions
                        self._stores[key] = installed_typestore(connection.msgtype)
                    last = max(last, log_time)
                    check.messages += 1
                    yield BagMessage(connection.topic, connection.msgtype, log_time,
                                     bytes(data), name, key)
        except (ReaderError, sqlite3.DatabaseError, OSError, ValueError, KeyError) as err:
            check.problems.append(f"{name}: unreadable after {check.messages} messages "
                                  f"({type(err).__name__}: {err}); the rest is lost")
            check.lose(last, END)
        check.complete = not check.problems

    def _remember(self, name: str, encoding: str, key: tuple[str, str]) -> None:
        if key not in self._stores and name:
            try:
                self._stores[key] = _store(name, encoding, key[1])
            except Exception as err:  # rosbags' parser errors: the schema text is not valid
                raise BagError(f"message type {name!r}: the bag's definition does not parse "
                               f"({type(err).__name__}: {err})") from None

    def decode(self, message: BagMessage) -> Any:
        """The message as an object with the fields of its definition (rosbags' CDR decoder)."""
        store = self._stores.get(message.schema_key)
        if store is None:
            raise BagError(f"unknown message type {message.msgtype or '(none)'!r} on topic "
                           f"{message.topic!r}: the bag carries no definition for it")
        try:
            return store.deserialize_cdr(message.data, message.msgtype)
        except Exception as err:  # rosbags raises struct/Index/Unicode errors on bad CDR
            raise BagError(f"{message.file}: a {message.msgtype} message on {message.topic} at "
                           f"log time {message.log_time_ns} ns does not decode "
                           f"({type(err).__name__}: {err})") from None

    def decode_or_lose(self, message: BagMessage) -> Any | None:
        """decode(), except that a message that does not decode is counted as damage of its
        file (lost at its log time) and None is returned: in a file without CRCs, bad bytes
        show only here. A bag-level problem (no definition for the type) still raises."""
        if message.schema_key not in self._stores:
            return self.decode(message)
        try:
            return self.decode(message)
        except BagError as err:
            check = self.checks.get(message.file)
            if check is None:
                raise
            check.problems.append(str(err))
            check.lose(message.log_time_ns, message.log_time_ns)
            return None
