"""Synthetic robot-interface traffic for tests and benchmarks of the bag path: a small spec,
lockstep episodes as real myoe_msgs messages, and a bag recorded from them exactly as the
recorder node records (through bags.recording.Recorder), without DDS."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from myoe_agent.bags.recording import Recorder, RecorderOptions, bag_custom_data
from myoe_agent.bags.typestore import ACTION, OBSERVATION
from myoe_agent.bags.writer import EpisodeBagWriter
from myoe_robot_interface.spec import RobotSpec

TOPICS = {"observation": "/observation", "action": "/action"}
Stream = list[tuple[str, int, Any]]  # (role, stamp ns, message)


def small_spec(cameras: tuple[str, ...] = ("front",), image_size: int = 8, state_dim: int = 4,
               action_dim: int = 2, goal_dim: int = 3) -> RobotSpec:
    return RobotSpec(robot="synthetic", task="reach", state_dim=state_dim,
                     action_dim=action_dim, action_low=(-1.0,) * action_dim,
                     action_high=(1.0,) * action_dim, camera_names=cameras,
                     image_height=image_size, image_width=image_size, goal_dim=goal_dim,
                     max_episode_steps=50)


def _time(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def episode_stream(spec: RobotSpec, episode_id: int, steps: int, *, seed: int = 0,
                   success_from: int | None = None, start_ns: int = 1_000_000_000,
                   period_ns: int = 10_000_000, terminal: bool = False) -> Stream:
    """Observation 0, action 0, observation 1, ... observation `steps` (is_last) of one
    lockstep episode with random contents; success from step `success_from` on."""
    from myoe_robot_interface import conversions

    rng = np.random.default_rng(seed)
    stream: Stream = []
    for t in range(steps + 1):
        stamp = start_ns + 2 * t * period_ns
        obs = {"state": rng.normal(size=spec.state_dim).astype(np.float32),
               "images": {c: rng.integers(0, 256, (spec.image_height, spec.image_width, 3),
                                          dtype=np.uint8) for c in spec.camera_names},
               "goal": rng.normal(size=spec.goal_dim).astype(np.float32) if spec.goal_dim
               else None,
               "reward": 0.0 if t == 0 else float(rng.normal()),
               "success": success_from is not None and t >= success_from,
               "is_first": t == 0, "is_last": t == steps, "is_terminal": terminal and t == steps}
        stream.append(("observation", stamp, conversions.make_observation(
            obs, episode_id=episode_id, step=t, stamp=_time(stamp), frame_id=spec.robot)))
        if t < steps:
            action = rng.uniform(-1, 1, spec.action_dim).astype(np.float32)
            stream.append(("action", stamp + period_ns, conversions.make_action(
                action, episode_id=episode_id, step=t, stamp=_time(stamp + period_ns))))
    return stream


def record(path: str | Path, spec: RobotSpec, stream: Iterable[tuple[str, int, Any]],
           options: RecorderOptions | None = None,
           topics: dict[str, str] | None = None, close: bool = True) -> Recorder:
    """Record a stream into a bag folder the way the recorder node does (log time = stamp)."""
    from rclpy.serialization import serialize_message

    topics = dict(topics or TOPICS)
    writer = EpisodeBagWriter(path, {topics["observation"]: OBSERVATION,
                                     topics["action"]: ACTION},
                              custom_data=bag_custom_data(spec, topics))
    recorder = Recorder(writer, options or RecorderOptions(close_delay_s=0.0))
    for role, stamp, msg in stream:
        data = serialize_message(msg)
        if role == "observation":
            recorder.on_observation(observation_fields(msg), topics[role], stamp, data)
        else:
            recorder.on_action(action_fields(msg), topics[role], stamp, data)
        recorder.tick(stamp)
    if close:
        recorder.close()
    return recorder


def observation_fields(msg: Any) -> dict[str, Any]:
    return {"episode_id": msg.episode_id, "step": msg.step, "is_first": msg.is_first,
            "is_last": msg.is_last, "success": msg.success}


def action_fields(msg: Any) -> dict[str, Any]:
    return {"episode_id": msg.episode_id, "step": msg.step}
