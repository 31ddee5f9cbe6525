"""Bag -> episodes in the replay server's format (core/episode.py), checked against the
robot's spec, labelled (core/labels.py) and written with core.episode_io.

Each observation is paired with the action that answers it (same episode_id and step): row t
of an episode is observation t plus action t (zeros on the last row). An episode whose start or
end was not recorded is *truncated*: it is reported and skipped, and every complete episode
is still converted. Anything else that is wrong (missing topic, unknown type, wrong dimension,
out-of-order or duplicated stamps, missing steps or actions) raises BagError naming it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from myoe_agent.bags import metadata as md
from myoe_agent.bags.episode_rows import (
    ActionRecord,
    ObsRecord,
    build_episode,
    index_actions,
    segments,
)
from myoe_agent.bags.errors import BagError
from myoe_agent.bags.reader import BagReader
from myoe_agent.bags.typestore import ACTION, OBSERVATION
from myoe_agent.core.episode import Episode
from myoe_agent.core.spec import RobotSpec

# Fields that shape an episode: a bag that differs from the task's spec here cannot be used.
SHAPE_FIELDS = ("state_dim", "action_dim", "goal_dim", "camera_names", "image_height",
                "image_width", "action_low", "action_high")


@dataclasses.dataclass
class ConvertedEpisode:
    """One converted, labelled episode and the metadata its file carries."""

    episode: Episode
    metadata: dict[str, Any]


@dataclasses.dataclass
class ConversionReport:
    """What one bag gave: the episodes, the ones skipped as truncated, and warnings."""

    bag: Path
    spec: RobotSpec
    episodes: list[ConvertedEpisode] = dataclasses.field(default_factory=list)
    truncated: list[str] = dataclasses.field(default_factory=list)
    warnings: list[str] = dataclasses.field(default_factory=list)
    files: list[Path] = dataclasses.field(default_factory=list)

    @property
    def steps(self) -> int:
        return sum(len(e.episode["reward"]) - 1 for e in self.episodes)


def _same(field: str, have: Any, want: Any) -> bool:
    if field in ("action_low", "action_high"):
        return len(have) == len(want) and bool(np.allclose(have, want, atol=1e-6))
    if field == "camera_names":  # the task may use fewer cameras: the others are dropped
        return set(want) <= set(have)
    return have == want


def check_spec(bag_spec: RobotSpec, expected: RobotSpec) -> list[str]:
    """Raise BagError if the bag's spec cannot feed the expected task; warnings otherwise.
    The task may use a subset of the recorded cameras (the converter drops the others)."""
    for field in ("robot", "task") + SHAPE_FIELDS:
        have, want = getattr(bag_spec, field), getattr(expected, field)
        if field in ("image_height", "image_width") and not expected.camera_names:
            continue
        if not _same(field, have, want):
            raise BagError(f"the bag's spec has {field}={have!r}, the task's spec "
                           f"{field}={want!r}")
    return [f"the bag's spec has {f.name}={getattr(bag_spec, f.name)!r}, the task's "
            f"{getattr(expected, f.name)!r}" for f in dataclasses.fields(RobotSpec)
            if getattr(bag_spec, f.name) != getattr(expected, f.name)
            and f.name not in SHAPE_FIELDS + ("robot", "task", "goal_description")]


def bag_spec(reader: BagReader, expected: RobotSpec | None
             ) -> tuple[RobotSpec, RobotSpec, list[str]]:
    """(recorded spec, spec to convert to, warnings): the spec recorded in the bag, checked
    against `expected` (the task's) when given."""
    recorded = md.custom_json(reader.custom_data, md.KEY_SPEC)
    if recorded is None:
        if expected is None:
            raise BagError(f"{reader.path}: no RobotSpec in metadata.yaml custom_data "
                           f"[{md.KEY_SPEC!r}]; give the task's spec (--spec)")
        return expected, expected, [f"{reader.path.name}: no recorded spec; checked against "
                                    f"the one given"]
    try:
        spec = RobotSpec.from_dict(recorded)
    except (TypeError, ValueError) as err:
        raise BagError(f"{reader.path}: the recorded RobotSpec is invalid ({err})") from None
    if expected is None:
        return spec, spec, []
    return spec, expected, check_spec(spec, expected)


def _topic_names(reader: BagReader) -> dict[str, str]:
    """Which topic holds observations and which actions: named by the recorder, else found
    by type; checked against metadata.yaml's topic list when there is one."""
    named = md.custom_json(reader.custom_data, md.KEY_TOPICS) or {}
    wanted = {"observation": OBSERVATION, "action": ACTION}
    listed = reader.topics
    for role, msgtype in wanted.items():
        name = named.get(role)
        candidates = [t for t, ty in listed.items() if ty == msgtype]
        if name is None and listed:
            if len(candidates) > 1:
                raise BagError(f"{reader.path}: several {msgtype} topics {candidates}; the bag "
                               f"does not say which is the robot's {role}")
            name = candidates[0] if candidates else None
        if listed and name not in listed:
            odd = [f"{t} ({ty})" for t, ty in listed.items() if t.rstrip("/").endswith(role)]
            if odd:
                raise BagError(f"{reader.path}: unknown message type on the {role} topic: "
                               f"{odd[0]}, expected {msgtype}")
            raise BagError(f"{reader.path}: missing topic: no {msgtype} topic for the {role}s "
                           f"(topics: {sorted(listed)})")
        if name is not None and listed and listed[name] != msgtype:
            raise BagError(f"{reader.path}: unknown message type {listed[name]!r} on topic "
                           f"{name!r}, expected {msgtype}")
        if name is not None:
            named[role] = name
    return named


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def collect(reader: BagReader, progress: bool = True) -> tuple[list[ObsRecord],
                                                                list[ActionRecord]]:
    """Decode the observation and action messages of a bag, in recorded order."""
    from tqdm import tqdm

    from myoe_agent import conversions  # rclpy-generated types load only when converting

    names = _topic_names(reader)
    total = (reader.metadata or {}).get("message_count")
    observations: list[ObsRecord] = []
    actions: list[ActionRecord] = []
    mb = 0.0
    with tqdm(total=total, unit="msg", desc=reader.path.name, disable=not progress,
              leave=False) as bar:
        for message in reader.messages():
            bar.update(1)
            mb += len(message.data) / 1e6
            role = _role(message, names)
            if role == "observation":
                msg = reader.decode(message)
                try:
                    row = conversions.observation_to_arrays(msg)
                except ValueError as err:
                    raise BagError(f"{message.topic} episode {msg.episode_id} step {msg.step}: "
                                   f"{err}") from None
                observations.append(ObsRecord(int(msg.episode_id), int(msg.step), _stamp(msg),
                                              row, message.file))
            elif role == "action":
                msg = reader.decode(message)
                actions.append(ActionRecord(int(msg.episode_id), int(msg.step), _stamp(msg),
                                            np.asarray(msg.values, np.float32)))
            if bar.n % 500 == 0:
                bar.set_postfix(observations=len(observations), MB=f"{mb:.1f}")
    for role, records in (("observation", observations), ("action", actions)):
        if not records:
            where = names.get(role, "any topic")
            raise BagError(f"{reader.path}: missing topic: no {role} messages on {where}")
    return observations, actions


def _role(message: Any, names: dict[str, str]) -> str | None:
    """'observation', 'action' or None for a message, fixing the topics on first sight."""
    for role, msgtype in (("observation", OBSERVATION), ("action", ACTION)):
        name = names.get(role)
        if name is None and message.msgtype == msgtype:
            names[role] = name = message.topic
        if message.topic == name:
            if message.msgtype != msgtype:
                raise BagError(f"unknown message type {message.msgtype!r} on topic "
                               f"{message.topic!r}, expected {msgtype}")
            return role
        if name is not None and message.msgtype == msgtype:
            raise BagError(f"several {msgtype} topics ({name}, {message.topic}); the bag does "
                           f"not say which is the robot's {role}")
    return None


def read_episodes(bag: str | Path, spec: RobotSpec | None = None, *, is_expert: bool = True,
                  progress: bool = True, cameras: Sequence[str] | None = None
                  ) -> ConversionReport:
    """Convert one bag in memory; see the module docstring for what is checked. `cameras`
    keeps only those recorded cameras (() for state-only episodes)."""
    from myoe_agent.core.labels import label_episode

    reader = BagReader(bag)
    recorded, spec, warnings = bag_spec(reader, spec)
    if cameras is not None:
        unknown = sorted(set(cameras) - set(spec.camera_names))
        if unknown:
            raise BagError(f"{reader.path}: cameras {unknown} were not recorded (the bag has "
                           f"{list(spec.camera_names)})")
        spec = dataclasses.replace(spec, camera_names=tuple(cameras))
    drop = set(recorded.image_keys) - set(spec.image_keys)
    report = ConversionReport(reader.path, spec, warnings=warnings)
    observations, actions = collect(reader, progress)
    report.warnings.extend(reader.problems)
    entries = md.custom_json(reader.custom_data, md.KEY_EPISODES) or []
    robot = reader.custom_data.get(md.KEY_ROBOT, spec.robot)
    task = reader.custom_data.get(md.KEY_TASK, spec.task)
    index = index_actions(actions)
    found, unread = segments(observations, entries)
    for entry in unread:
        report.truncated.append(f"episode {entry.get('index', '?')} (id {entry.get('episode_id')}"
                                f", {entry.get('file', '?')}): listed in metadata.yaml but none "
                                f"of its observations could be read (damaged file)")
    for number, segment in enumerate(found):
        number = int((segment.entry or {}).get("index", number))
        episode, problem = build_episode(segment, index, spec, report.warnings, drop)
        if problem is not None:
            report.truncated.append(f"episode {number} (id {segment.episode_id}, "
                                    f"{segment.file}): {problem}")
            continue
        meta = {"source_bag": reader.path.name, "bag_file": segment.file,
                "episode_index": number, "episode_id": segment.episode_id, "robot": robot,
                "task": task, "is_expert": bool(is_expert), "steps": len(episode["reward"]) - 1,
                "success": bool(episode["success"].any()), "spec": spec.to_dict(),
                "end": segment.end}
        report.episodes.append(ConvertedEpisode(label_episode(episode, is_expert), meta))
    return report


def convert_bag(bag: str | Path, out_dir: str | Path, spec: RobotSpec | None = None, *,
                is_expert: bool = True, progress: bool = True, overwrite: bool = False,
                cameras: Sequence[str] | None = None, limit: int | None = None,
                check: Callable[[ConversionReport], None] | None = None) -> ConversionReport:
    """Convert one bag and write each episode (the first `limit` ones) to
    out_dir/<bag>_ep<index>.safetensors; `check(report)` may raise BagError before anything is
    written."""
    from myoe_agent.core.episode_io import save_episode

    report = read_episodes(bag, spec, is_expert=is_expert, progress=progress, cameras=cameras)
    if check is not None:
        check(report)
    if limit is not None:
        report.episodes = report.episodes[:max(0, limit)]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for converted in report.episodes:
        name = f"{report.bag.name}_ep{converted.metadata['episode_index']:03d}.safetensors"
        path = out / name
        if path.exists() and not overwrite:
            raise BagError(f"{path} exists; pass overwrite=True (--overwrite) to replace it")
        save_episode(path, converted.episode, converted.metadata)
        report.files.append(path)
    return report
