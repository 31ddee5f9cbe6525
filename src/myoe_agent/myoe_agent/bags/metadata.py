"""rosbag2 metadata.yaml (version 9, Jazzy) for a bag split into one MCAP file per episode, and
the MYOE keys kept in its custom_data: robot, task, RobotSpec JSON, topics, episode boundaries."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from io import StringIO
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2.metadata import dump_qos_v9
from ruamel.yaml import YAML
from ruamel.yaml.error import YAMLError

from myoe_agent.bags.errors import BagError

VERSION = 9
FORMAT = "myoe-demo-bag-1"
ROS_DISTRO = "jazzy"
KEY_FORMAT = "myoe.format"
KEY_ROBOT = "myoe.robot"
KEY_TASK = "myoe.task"
KEY_SPEC = "myoe.spec"
KEY_TOPICS = "myoe.topics"
KEY_EPISODES = "myoe.episodes"


@dataclasses.dataclass
class TopicStats:
    """One topic of the bag: its type, hash, offered QoS and message count."""

    name: str
    msgtype: str
    rihs01: str
    qos: Sequence[Qos] = ()
    count: int = 0


@dataclasses.dataclass
class FileStats:
    """One storage file of the bag (one episode)."""

    path: str
    start_ns: int
    end_ns: int
    count: int


def build_metadata(files: Sequence[FileStats], topics: Sequence[TopicStats],
                   custom_data: dict[str, str]) -> dict[str, Any]:
    """The rosbag2_bagfile_information mapping `ros2 bag info/play` read."""
    bad = [k for k, v in custom_data.items() if not isinstance(v, str)]
    if bad:
        raise BagError(f"custom_data values must be strings, not for {bad}")
    counted = [f for f in files if f.count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.end_ns for f in counted), default=0)
    return {"rosbag2_bagfile_information": {
        "version": VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [f.path for f in files],
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype, "serialization_format": "cdr",
                                "offered_qos_profiles": dump_qos_v9(list(t.qos)),
                                "type_description_hash": t.rihs01},
             "message_count": t.count} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": f.path, "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                   "duration": {"nanoseconds": max(0, f.end_ns - f.start_ns)},
                   "message_count": f.count} for f in files],
        "custom_data": dict(custom_data),
        "ros_distro": ROS_DISTRO,
    }}


def write_metadata(bag: Path, metadata: dict[str, Any]) -> None:
    """Replace bag/metadata.yaml atomically and durably (a crash leaves the old or the new)."""
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    yaml.width = 1 << 16  # one line per value, as rosbag2 writes it
    text = StringIO()
    yaml.dump(metadata, text)
    tmp = bag / "metadata.yaml.tmp"
    with open(tmp, "w", encoding="utf8") as f:
        f.write(text.getvalue())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, bag / "metadata.yaml")
    fsync_dir(bag)


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_metadata(bag: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information of bag/metadata.yaml, with a clear error if unreadable."""
    path = Path(bag) / "metadata.yaml"
    try:
        data = YAML(typ="safe").load(path.read_text(encoding="utf8"))
    except OSError as err:
        raise BagError(f"{path}: cannot read ({err.strerror})") from None
    except YAMLError as err:
        raise BagError(f"{path}: not valid YAML ({err})") from None
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise BagError(f"{path}: no rosbag2_bagfile_information mapping")
    info = data["rosbag2_bagfile_information"]
    if info.get("version", 0) > VERSION:
        raise BagError(f"{path}: rosbag2 metadata version {info.get('version')} is newer than "
                       f"{VERSION}")
    return info


def custom_json(custom: dict[str, str] | None, key: str) -> Any:
    """A JSON value of custom_data, or None when the key is absent."""
    if not custom or key not in custom:
        return None
    try:
        return json.loads(custom[key])
    except (TypeError, json.JSONDecodeError) as err:
        raise BagError(f"custom_data[{key!r}] is not valid JSON ({err})") from None


def to_bag_qos(profile) -> Qos:
    """An rclpy QoSProfile as rosbags' Qos (for offered_qos_profiles in metadata.yaml); read by
    attribute, so this module needs no rclpy."""
    def span(duration) -> QosTime:
        ns = int(duration.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               span(profile.deadline), span(profile.lifespan),
               QosLiveliness(int(profile.liveliness)), span(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))
