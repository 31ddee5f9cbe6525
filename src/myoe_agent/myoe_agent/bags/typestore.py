"""Message definitions for bags: ROS 2 Jazzy's standard types plus myoe_msgs, registered from the
.msg files the ament index points at, with the RIHS01 type hashes `ros2 bag` expects."""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore
from rosbags.typesys.store import Typestore

from myoe_agent.bags.errors import BagError

MSG_PACKAGES = ("myoe_msgs",)

OBSERVATION = "myoe_msgs/msg/Observation"
ACTION = "myoe_msgs/msg/Action"
JOINT_STATE = "sensor_msgs/msg/JointState"
IMAGE = "sensor_msgs/msg/Image"


def package_msg_dir(package: str) -> Path:
    """The installed msg/ folder of an interface package, found through the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, KeyError, ValueError) as err:
        raise BagError(f"interface package {package!r} is not in the ament index "
                       f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r}); "
                       f"build and source the workspace ({err})") from None
    msg_dir = share / "msg"
    if not msg_dir.is_dir():
        raise BagError(f"{package} has no msg/ folder at {msg_dir}")
    return msg_dir


def register_msg_dir(store: Typestore, msg_dir: Path, package: str) -> list[str]:
    """Register every <Name>.msg of one package folder; returns the type names."""
    types = {}
    for path in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    if not types:
        raise BagError(f"no .msg files in {msg_dir}")
    store.register(types)
    return sorted(types)


def make_typestore(msg_dirs: dict[str, Path] | None = None) -> Typestore:
    """Jazzy's standard types plus the project's interfaces (package -> msg folder; by default
    found through the ament index)."""
    store = _rosbags_typestore(Stores.ROS2_JAZZY)
    dirs = msg_dirs if msg_dirs is not None else {p: package_msg_dir(p) for p in MSG_PACKAGES}
    for package, msg_dir in dirs.items():
        register_msg_dir(store, Path(msg_dir), package)
    return store


@functools.lru_cache(maxsize=1)
def default_typestore() -> Typestore:
    """The process-wide typestore of make_typestore() (built once)."""
    return make_typestore()


def definition(store: Typestore, msgtype: str) -> tuple[str, str]:
    """(ros2msg definition text with its dependencies, RIHS01 hash) of a registered type."""
    if msgtype not in store.fielddefs:
        raise BagError(f"unknown message type {msgtype!r}: not a Jazzy standard type nor one "
                       f"of {', '.join(MSG_PACKAGES)}")
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return text, store.hash_rihs01(msgtype)


def store_from_schemas(schemas: Iterable[tuple[str, str, str]]) -> Typestore:
    """A typestore made only from a bag's own schemas (name, encoding, text), so a bag decodes
    with the definitions it was recorded with, whatever this build's interfaces are now."""
    store = Typestore()
    for name, encoding, text in schemas:
        if name in store.fielddefs:
            continue
        if encoding == "ros2msg":
            store.register(get_types_from_msg(text, name))
        elif encoding == "ros2idl":
            store.register(get_types_from_idl(text))
        else:
            raise BagError(f"message type {name!r} has schema encoding {encoding!r}; only "
                           f"ros2msg and ros2idl are supported")
    return store
