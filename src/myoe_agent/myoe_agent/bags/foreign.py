"""A bag of standard topics -> episodes, as a BagMapping (bags/mapping.py) says: the streams are
collected in log-time order, split into episodes, resampled to the control rate, labelled and
checked like the recorder's episodes (damaged stretches, header stamps that jump back)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from myoe_agent.bags.converter import ConversionReport, ConvertedEpisode
from myoe_agent.bags.episode_rows import damage
from myoe_agent.bags.errors import BagError
from myoe_agent.bags.mapping import (
    IMAGE_TYPES,
    BagMapping,
    Stream,
    header_stamp,
    image,
    robot_spec,
    vector,
    vector_names,
)
from myoe_agent.bags.reader import BagReader
from myoe_robot_interface.spec import IMAGE_PREFIX


@dataclasses.dataclass
class Window:
    """One episode before resampling: its log-time bounds and where it sits among the others."""

    lo: int
    hi: int
    files: set[str]
    index: int


def collect_streams(reader: BagReader, mapping: BagMapping) -> dict[str, Stream]:
    """The mapped topics' values: 'state', 'image/<camera>', 'action', 'episode', 'success'."""
    roles: dict[str, list[str]] = {}
    roles.setdefault(mapping.state.topic, []).append("state")
    for name, topic in mapping.cameras.items():
        roles.setdefault(topic, []).append(IMAGE_PREFIX + name)
    if mapping.action_source is not None:
        roles.setdefault(mapping.action_source.topic, []).append("action")
    for role, topic in (("episode", mapping.episode_topic), ("success", mapping.success_topic)):
        if topic:
            roles.setdefault(topic, []).append(role)
    streams = {role: Stream() for names in roles.values() for role in names}
    seen: dict[str, str] = {}
    for message in reader.messages():
        seen.setdefault(message.topic, message.msgtype)
        if message.topic not in roles:
            continue
        msg = reader.decode_or_lose(message)
        if msg is None:
            continue
        for role in roles[message.topic]:
            value = _value(role, msg, message.msgtype, mapping, message.topic)
            stream = streams[role]
            if role in ("state", "action"):
                source = mapping.state if role == "state" else mapping.action_source
                if not stream.names:
                    stream.names = vector_names(msg, source)
                if len(value) != len(stream.names):
                    raise BagError(f"{message.topic}: the message logged at "
                                   f"{message.log_time_ns} ns has {len(value)} {role} values, "
                                   f"the first had {len(stream.names)}")
            stream.add(message.log_time_ns, value, header_stamp(msg), message.file)
    for role, stream in streams.items():
        if not stream.times:
            topic = next(t for t, names in roles.items() if role in names)
            if role in ("episode", "success"):
                continue
            have = ", ".join(f"{t} ({ty})" for t, ty in sorted(seen.items())) or "none"
            if reader.damage:
                raise BagError(f"{reader.path}: no intact messages on {topic} for the {role}; "
                               f"{'; '.join(reader.damage[:2])}")
            raise BagError(f"{reader.path}: missing topic: no messages on {topic} for the "
                           f"{role} (topics in the bag: {have})")
        stream.sort()
    return streams


def _value(role: str, msg: Any, msgtype: str, mapping: BagMapping, topic: str) -> Any:
    if role == "state":
        return vector(msg, mapping.state)
    if role == "action":
        return vector(msg, mapping.action_source)
    if role.startswith(IMAGE_PREFIX):
        if msgtype not in IMAGE_TYPES:
            raise BagError(f"{topic}: camera messages must be {' or '.join(IMAGE_TYPES)}, "
                           f"not {msgtype}")
        return image(msg, msgtype, mapping.image_size, topic)
    if role == "success":
        if not hasattr(msg, "data"):
            raise BagError(f"{topic}: success messages need a boolean data field "
                           f"(std_msgs/msg/Bool), not {msgtype}")
        return bool(msg.data)
    return None


def windows(streams: dict[str, Stream], mapping: BagMapping, files: list[Path]
            ) -> list[Window]:
    """The state stream split into episodes as mapping.episodes says."""
    state = streams["state"]
    times = state.times
    groups: list[list[int]] = []
    if mapping.episode_per_file:
        for path in files:
            group = [i for i, f in enumerate(state.files) if f == path.name]
            if group:
                groups.append(group)
    elif mapping.episode_topic:
        marks = [int(t) for t in streams["episode"].times]
        if not marks:
            raise BagError(f"no messages on the episode topic {mapping.episode_topic}")
        for j, start in enumerate(marks):
            end = marks[j + 1] - 1 if j + 1 < len(marks) else 2**63 - 1
            group = list(state.between(start, end))
            if group:
                groups.append(group)
    else:
        gap = int(mapping.episode_gap_s * 1e9)
        group = [0]
        for i in range(1, len(times)):
            if times[i] - times[i - 1] > gap:
                groups.append(group)
                group = []
            group.append(i)
        groups.append(group)
    out = []
    for index, group in enumerate(groups):
        lo, hi = int(times[group[0]]), int(times[group[-1]])
        touched = {stream.files[i] for stream in streams.values()
                   for i in stream.between(lo, hi)}
        out.append(Window(lo, hi, touched, index))
    return out


def resample(window: Window, streams: dict[str, Stream], mapping: BagMapping
             ) -> tuple[dict[str, np.ndarray] | None, str | None]:
    """(rows, None) or (None, why the episode cannot be used)."""
    state = streams["state"]
    needed = ["state"] + [IMAGE_PREFIX + c for c in mapping.cameras] + (
        ["action"] if "action" in streams else [])
    starts = [streams[role].first_after(window.lo) for role in needed]
    missing = [role for role, start in zip(needed, starts) if start is None
               or start > window.hi]
    if missing:
        return None, f"no {', '.join(missing)} message between {window.lo} and {window.hi} ns"
    indices = list(state.between(window.lo, window.hi))
    back = next((i for a, i in zip(indices, indices[1:])
                 if state.stamps[a] and state.stamps[i] < state.stamps[a]), None)
    if back is not None:
        return None, (f"header stamps of {mapping.state.topic} jump back at log time "
                      f"{int(state.times[back])} ns ({state.stamps[back]} ns after "
                      f"{state.stamps[back - 1]} ns)")
    t0 = max(starts)
    grid = list(range(t0, window.hi + 1, mapping.period_ns))
    if len(grid) < 2:
        return None, (f"shorter than two control steps ({(window.hi - t0) / 1e9:.3f} s at "
                      f"{mapping.control_rate_hz} Hz)")
    rows = {role: np.stack([streams[role].at(t, window.lo) for t in grid]) for role in needed}
    rows["times"] = np.asarray(grid, np.int64)
    return rows, None


def actions(rows: dict[str, np.ndarray], mapping: BagMapping) -> np.ndarray:
    """[T, A]: the action topic's values, or the state's joint positions `lookahead` rows
    later (the teach mode's recovered actions); zeros on the last row."""
    steps = len(rows["state"])
    if mapping.action_source is not None:
        out = rows["action"].astype(np.float32).copy()
    else:
        names = mapping.state.names()
        columns = [names.index(f"{j}.position") for j in mapping.action_joints] \
            if mapping.action_joints else list(range(rows["state"].shape[1]))
        later = np.minimum(np.arange(steps) + mapping.action_lookahead, steps - 1)
        out = rows["state"][later][:, columns].astype(np.float32)
    out[-1] = 0.0
    return out


def success(rows: dict[str, np.ndarray], window: Window, streams: dict[str, Stream],
            mapping: BagMapping) -> np.ndarray:
    steps = len(rows["state"])
    flags = np.zeros(steps, np.bool_)
    if mapping.success_topic:
        stream = streams["success"]
        flags[:] = [bool(stream.at(int(t), window.lo)) for t in rows["times"]]
    else:
        flags[-(mapping.success_last_k or 1):] = True
    return flags


def read_mapped(bag: str | Path, mapping: BagMapping, *, is_expert: bool = True,
                progress: bool = True) -> ConversionReport:
    """Convert one bag of standard topics in memory, as the mapping says."""
    from myoe_agent.core.data.episode import EpisodeError, validate
    from myoe_agent.core.data.labels import label_episode

    del progress  # decoding the mapped topics is the work; no bar for it yet
    reader = BagReader(bag)
    streams = collect_streams(reader, mapping)
    found = windows(streams, mapping, reader.files)
    built: list[tuple[Window, dict[str, np.ndarray]]] = []
    dropped: list[str] = []
    for k, window in enumerate(found):
        before = found[k - 1].hi if k else -1
        after = found[k + 1].lo if k + 1 < len(found) else 2**63
        where = f"episode {window.index} ({', '.join(sorted(window.files))}, log times " \
                f"{window.lo}..{window.hi} ns)"
        hurt = [f for f in sorted(window.files) if reader.checks.get(f) is not None
                and damage(reader.checks[f].lost, before, after)]
        if hurt:
            dropped.append(f"{where}: its file is damaged where it may hold part of this "
                           f"episode ({reader.checks[hurt[0]].problems[0]})")
            continue
        rows, problem = resample(window, streams, mapping)
        if problem is not None:
            dropped.append(f"{where}: {problem}")
            continue
        built.append((window, rows))
    state_names = streams["state"].names
    action_dim = len(streams["action"].names) if "action" in streams else \
        len(mapping.action_joints) or len(state_names)
    spec = robot_spec(mapping, max((len(r["state"]) - 1 for _, r in built), default=1),
                      state_names, action_dim)
    report = ConversionReport(reader.path, spec, truncated=dropped,
                              warnings=list(reader.problems), damage=list(reader.damage))
    for window, rows in built:
        steps = len(rows["state"])
        episode = {key: rows[key].astype(np.uint8) for key in spec.image_keys}
        episode["state"] = rows["state"].astype(np.float32)
        raw = actions(rows, mapping)
        episode["action"] = spec.clip_action(raw)
        clipped = int((episode["action"] != raw).any(axis=1).sum())
        if clipped:
            report.warnings.append(f"episode {window.index}: {clipped} actions outside the "
                                   f"mapping's bounds were clipped")
        episode["success"] = success(rows, window, streams, mapping)
        episode["reward"] = episode["success"].astype(np.float32)
        episode["is_first"] = np.arange(steps) == 0
        episode["is_last"] = np.arange(steps) == steps - 1
        episode["is_terminal"] = np.zeros(steps, np.bool_)
        try:
            validate(episode, spec)
        except EpisodeError as err:
            raise BagError(f"episode {window.index}: {err}") from None
        meta = {"source_bag": reader.path.name, "bag_file": sorted(window.files)[0],
                "episode_index": window.index, "episode_id": window.index,
                "robot": spec.robot, "task": spec.task, "is_expert": bool(is_expert),
                "steps": steps - 1, "success": bool(episode["success"].any()),
                "spec": spec.to_dict(), "end": "mapping"}
        report.episodes.append(ConvertedEpisode(label_episode(episode, is_expert), meta))
    return report
