"""Read a bag's messages in recorded order, tolerating truncation: a rosbag2 folder (its
metadata.yaml lists the files), a folder of .mcap files without metadata, or one .mcap file.

Files are streamed record by record with `mcap`'s StreamReader, so a file that lost its end
(a recorder killed mid-write) still yields every message before the damage; the damage is
reported in `problems`. Messages decode with the bag's own schemas (see typestore)."""

from __future__ import annotations

import dataclasses
import re
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys.store import Typestore

from myoe_agent.bags import metadata as md
from myoe_agent.bags.errors import BagError
from myoe_agent.bags.typestore import store_from_schemas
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
                raise BagError(f"{self.path}: only MCAP bags are supported (.mcap files or "
                               f"rosbag2 folders with storage_identifier mcap)")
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

    def _listed_files(self, info: dict[str, Any]) -> list[Path]:
        storage = info.get("storage_identifier")
        if storage != "mcap":
            raise BagError(f"{self.path}: storage {storage!r} is not supported, only mcap")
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
        """Every message of every file, in file order and recorded order within a file."""
        for path in self.files:
            yield from self._file_messages(path)

    def _file_messages(self, path: Path) -> Iterator[BagMessage]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        count = 0
        try:
            with open(path, "rb") as stream:
                for record in StreamReader(stream, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                        self._remember(record)
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels.get(record.channel_id)
                        if channel is None:
                            raise BagError(f"{path.name}: message on unknown channel "
                                           f"{record.channel_id}")
                        schema = schemas.get(channel.schema_id)
                        key = (schema.name, schema.data.decode()) if schema else ("", "")
                        count += 1
                        yield BagMessage(channel.topic, key[0], record.log_time,
                                         bytes(record.data), path.name, key)
        except (McapError, EOFError, struct.error, ValueError, OSError) as err:
            if isinstance(err, BagError):
                raise
            self.problems.append(f"{path.name}: unreadable after {count} messages, the file is "
                                 f"truncated or damaged ({type(err).__name__}: {err})")

    def _remember(self, schema: Schema) -> None:
        key = (schema.name, schema.data.decode())
        if key not in self._stores and schema.name:
            self._stores[key] = store_from_schemas([(schema.name, schema.encoding, key[1])])

    def decode(self, message: BagMessage) -> Any:
        """The message as an object with the fields of its definition (rosbags' CDR decoder)."""
        store = self._stores.get(message.schema_key)
        if store is None:
            raise BagError(f"unknown message type {message.msgtype or '(none)'!r} on topic "
                           f"{message.topic!r}: the bag carries no definition for it")
        return store.deserialize_cdr(message.data, message.msgtype)
