"""What the recorder node decides, without ROS: which messages belong to which episode, when an
episode starts and ends, and what the bag's metadata says about it.

Boundaries come from the robot's flags (`flags`: an episode starts at an observation with
is_first and ends at one with is_last) or from the start/stop services (`service`: from the
next observation after start to the last one before stop, for a person teaching a robot that
runs freely). An episode may also be cut a few steps after its first success. An ended episode's
file stays open `close_delay_s` for late actions and camera frames, then is closed."""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Mapping
from typing import Any

from myoe_agent.bags import metadata as md
from myoe_agent.bags.writer import EpisodeBagWriter
from myoe_robot_interface.spec import RobotSpec

BOUNDARIES = ("flags", "service")
COMPLETE_ENDS = ("is_last", "success_cut", "stop_service")


@dataclasses.dataclass(frozen=True)
class RecorderOptions:
    boundaries: str = "flags"
    steps_after_success: int = -1  # >= 0: end the episode this many steps after a success
    max_episodes: int = 0  # stop after this many complete episodes (0: never)
    close_delay_s: float = 0.5
    keep_incomplete: bool = True  # list incomplete episodes in the bag (the converter skips)
    skip_episodes: int = 0  # flags: leave out the first episodes (DDS discovery warm-up)

    def __post_init__(self) -> None:
        if self.boundaries not in BOUNDARIES:
            raise ValueError(f"boundaries must be one of {BOUNDARIES}, got {self.boundaries!r}")
        if self.max_episodes < 0 or self.close_delay_s < 0 or self.skip_episodes < 0:
            raise ValueError("max_episodes, close_delay_s and skip_episodes must not be "
                             "negative")


@dataclasses.dataclass
class _Episode:
    episode_id: int
    first_step: int
    started_first: bool
    last_step: int = -1
    observations: int = 0
    action_steps: set = dataclasses.field(default_factory=set)
    success: bool = False
    cut_at: int | None = None
    end: str | None = None
    deadline_ns: int = 0


def bag_custom_data(spec: RobotSpec, topics: Mapping[str, str]) -> dict[str, str]:
    """The bag-level custom_data: robot, task, spec JSON and which topic plays which role."""
    return {md.KEY_ROBOT: spec.robot, md.KEY_TASK: spec.task, md.KEY_SPEC: spec.to_json(),
            md.KEY_TOPICS: json.dumps(dict(topics), sort_keys=True)}


class Recorder:
    """Feeds an EpisodeBagWriter from the robot-interface messages (already serialized)."""

    def __init__(self, writer: EpisodeBagWriter, options: RecorderOptions) -> None:
        self.writer, self.options = writer, options
        self.current: _Episode | None = None
        self.armed = False
        self.complete_episodes = 0
        self.incomplete_episodes = 0
        self.steps = 0
        self.dropped = 0
        self.skipped: set[int] = set()  # episode ids left out by skip_episodes
        self.finished: list[dict[str, Any]] = []  # summaries of ended episodes, kept or not
        self.started = time.monotonic()

    @property
    def done(self) -> bool:
        limit = self.options.max_episodes
        return bool(limit) and self.complete_episodes >= limit

    def on_observation(self, fields: Mapping[str, Any], topic: str, now_ns: int,
                       data: bytes) -> None:
        """fields: episode_id, step, is_first, is_last, success of the observation."""
        cur = self.current
        episode_id, step = int(fields["episode_id"]), int(fields["step"])
        if cur is not None and episode_id != cur.episode_id:
            self._finish("interrupted" if cur.end is None else cur.end)
            cur = None
        if cur is not None and cur.end is not None:
            self.dropped += 1  # the rest of an episode ended early (cut or stopped)
            return
        if cur is None:
            if self.done or not self._may_begin(fields):
                self.dropped += 1
                return
            cur = self._begin(episode_id, step, bool(fields["is_first"]))
        self.writer.write(topic, now_ns, data)
        cur.observations += 1
        cur.last_step = step
        self.steps += 1
        self._update_end(cur, fields, now_ns)

    def _may_begin(self, fields: Mapping[str, Any]) -> bool:
        if self.options.boundaries == "service":
            return self.armed
        if not fields["is_first"]:
            return False
        if len(self.skipped) < self.options.skip_episodes:
            self.skipped.add(int(fields["episode_id"]))
        return int(fields["episode_id"]) not in self.skipped

    def _begin(self, episode_id: int, step: int, is_first: bool) -> _Episode:
        self.writer.begin_episode()
        self.armed = False
        self.current = _Episode(episode_id, step, is_first)
        return self.current

    def _update_end(self, cur: _Episode, fields: Mapping[str, Any], now_ns: int) -> None:
        step = int(fields["step"])
        if fields["success"] and not cur.success:
            cur.success = True
            if self.options.steps_after_success >= 0:
                cur.cut_at = step + self.options.steps_after_success
        if fields["is_last"]:
            self._end(cur, "is_last", now_ns)
        elif cur.cut_at is not None and step >= cur.cut_at:
            self._end(cur, "success_cut", now_ns)

    def _end(self, cur: _Episode, reason: str, now_ns: int) -> None:
        cur.end = reason
        cur.deadline_ns = now_ns + int(self.options.close_delay_s * 1e9)

    def on_action(self, fields: Mapping[str, Any], topic: str, now_ns: int, data: bytes) -> None:
        """fields: episode_id and step of the observation the action answers."""
        cur = self.current
        if cur is None or int(fields["episode_id"]) != cur.episode_id:
            self.dropped += 1
            return
        self.writer.write(topic, now_ns, data)
        cur.action_steps.add(int(fields["step"]))

    def on_other(self, topic: str, now_ns: int, data: bytes) -> None:
        """joint_states, camera images: kept while an episode's file is open."""
        if self.current is None:
            self.dropped += 1
            return
        self.writer.write(topic, now_ns, data)

    def tick(self, now_ns: int) -> None:
        """Close an ended episode once its grace period has passed."""
        cur = self.current
        if cur is not None and cur.end is not None and now_ns >= cur.deadline_ns:
            self._finish(cur.end)

    def start(self) -> tuple[bool, str]:
        if self.options.boundaries != "service":
            return False, "episodes start at the robot's is_first (boundaries:=flags)"
        if self.current is not None and self.current.end is None:
            return False, f"episode {self.current.episode_id} is being recorded; stop it first"
        self.armed = True
        return True, "recording starts at the next observation"

    def stop(self, now_ns: int) -> tuple[bool, str]:
        cur = self.current
        if cur is None or cur.end is not None:
            self.armed = False
            return False, "no episode is being recorded"
        self._end(cur, "stop_service", now_ns)
        return True, f"episode {cur.episode_id} ends at step {cur.last_step}"

    def close(self) -> None:
        """Finish the bag; an episode still running is kept as incomplete (end: shutdown)."""
        if self.current is not None:
            self._finish(self.current.end or "shutdown")
        self.writer.close()

    def _finish(self, end: str) -> None:
        cur, self.current = self.current, None
        missing = [s for s in range(cur.first_step, cur.last_step) if s not in cur.action_steps]
        boundary = self.options.boundaries
        complete = (end in COMPLETE_ENDS and (cur.started_first or boundary == "service")
                    and not missing)
        problem = "" if complete else (f"{len(missing)} actions were not recorded" if missing
                                       else f"ended by {end}")
        summary = {
            "episode_id": cur.episode_id, "boundary": boundary, "first_step": cur.first_step,
            "last_step": cur.last_step, "observations": cur.observations,
            "actions": len(cur.action_steps), "success": cur.success, "end": end,
            "complete": complete, "problem": problem}
        self.finished.append(summary)
        if complete:
            self.complete_episodes += 1
        else:
            self.incomplete_episodes += 1
        if not complete and not self.options.keep_incomplete:
            self.writer.discard_episode()
        else:
            self.writer.end_episode(summary)

    def progress(self) -> str:
        """One line: episodes, the current step, observations recorded, size, rate."""
        elapsed = max(time.monotonic() - self.started, 1e-9)
        cur = self.current
        now = f"episode {cur.episode_id} step {cur.last_step}" if cur else "between episodes"
        target = f"/{self.options.max_episodes}" if self.options.max_episodes else ""
        return (f"{self.complete_episodes}{target} episodes ({self.incomplete_episodes} "
                f"incomplete), {now}, {self.steps} observations, "
                f"{self.writer.bytes_written / 1e6:.1f} MB, {self.steps / elapsed:.0f} obs/s")
