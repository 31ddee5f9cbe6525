"""Conversions between the robot interface's messages (myoe_msgs Observation, Action, RobotSpec;
sensor_msgs Image) and numpy arrays.

Every node converts robot messages here and nowhere else (the learning graph's tensors and
episode chunks: `myoe_agent.tensor_conversions`). Readers check what arrives against the contract.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from myoe_msgs.msg import RobotSpec as RobotSpecMsg
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from myoe_robot_interface.spec import IMAGE_PREFIX, RobotSpec


class ConversionError(ValueError):
    """A message does not carry what its contract says."""


# --- images ----------------------------------------------------------------------------------

def array_to_image(image: np.ndarray, header: Header | None = None) -> Image:
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ConversionError(f"an image must be HxWx3 uint8, got {image.shape} {image.dtype}")
    msg = Image()
    if header is not None:
        msg.header = header
    msg.height, msg.width = int(image.shape[0]), int(image.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = msg.width * 3
    msg.data = np.ascontiguousarray(image).tobytes()
    return msg


def image_to_array(msg: Image) -> np.ndarray:
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ConversionError(f"image encoding {msg.encoding!r} is not supported (rgb8, bgr8)")
    data = np.frombuffer(bytes(msg.data) if not isinstance(msg.data, bytes) else msg.data,
                         np.uint8)
    if msg.step < msg.width * 3 or len(data) != msg.step * msg.height:
        raise ConversionError(f"image of {msg.width}x{msg.height} has {len(data)} bytes with "
                              f"step {msg.step}")
    image = data.reshape(msg.height, msg.step)[:, :msg.width * 3].reshape(
        msg.height, msg.width, 3)
    return image[..., ::-1].copy() if msg.encoding == "bgr8" else image.copy()


# --- observation / action --------------------------------------------------------------------

def stamp_now(clock: Any) -> Time:
    return clock.now().to_msg()


def make_observation(obs: Mapping[str, Any], *, episode_id: int, step: int, stamp: Time,
                     frame_id: str = "") -> Observation:
    """Build an Observation from a dict with keys state, images ({name: HxWx3}), goal, reward,
    success, is_first, is_last, is_terminal (missing arrays are sent empty)."""
    msg = Observation()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.episode_id = int(episode_id)
    msg.step = int(step)
    if obs.get("state") is not None:
        msg.state = np.asarray(obs["state"], np.float32).ravel().tolist()
    images = obs.get("images") or {}
    msg.camera_names = list(images)
    msg.images = [array_to_image(np.asarray(im), msg.header) for im in images.values()]
    if obs.get("goal") is not None:
        msg.goal = np.asarray(obs["goal"], np.float32).ravel().tolist()
    msg.reward = float(obs.get("reward", 0.0))
    for key in ("success", "is_first", "is_last", "is_terminal"):
        setattr(msg, key, bool(obs.get(key, False)))
    return msg


def observation_to_arrays(msg: Observation) -> dict[str, np.ndarray]:
    """An Observation as one episode row: state, image/<cam>, goal, reward and flags."""
    if len(msg.camera_names) != len(msg.images):
        raise ConversionError(f"{len(msg.camera_names)} camera names for {len(msg.images)} images")
    row: dict[str, np.ndarray] = {}
    if len(msg.state):
        row["state"] = np.asarray(msg.state, np.float32)
    for name, image in zip(msg.camera_names, msg.images):
        row[IMAGE_PREFIX + name] = image_to_array(image)
    if len(msg.goal):
        row["goal"] = np.asarray(msg.goal, np.float32)
    row["reward"] = np.float32(msg.reward)
    for key in ("success", "is_first", "is_last", "is_terminal"):
        row[key] = np.bool_(getattr(msg, key))
    return row


def observation_to_obs(msg: Observation) -> dict[str, Any]:
    """An Observation as the env API's observation dict (make_observation's inverse): state,
    images ({name: HxWx3}), goal, reward and flags."""
    row = observation_to_arrays(msg)
    obs: dict[str, Any] = {k: v for k, v in row.items() if not k.startswith(IMAGE_PREFIX)}
    obs["images"] = {k[len(IMAGE_PREFIX):]: v for k, v in row.items()
                     if k.startswith(IMAGE_PREFIX)}
    return obs


def make_action(values: np.ndarray, *, episode_id: int, step: int, stamp: Time,
                policy_version: int = 0) -> Action:
    msg = Action()
    msg.header.stamp = stamp
    msg.episode_id = int(episode_id)
    msg.step = int(step)
    msg.values = np.asarray(values, np.float32).ravel().tolist()
    msg.policy_version = int(policy_version)
    return msg


def action_to_array(msg: Action, action_dim: int) -> np.ndarray:
    """The action's values, checked: exactly `action_dim` finite numbers."""
    values = np.asarray(msg.values, np.float32)
    if values.shape != (action_dim,):
        raise ConversionError(f"action has {values.size} values, the robot takes {action_dim}")
    if not np.isfinite(values).all():
        raise ConversionError(f"action has non-finite values: {values.tolist()}")
    return values


# --- batches of N environments (a sim bridge with num_envs > 1) ------------------------------

def observation_batch_to_rows(msg: ObservationBatch) -> tuple[list[dict[str, np.ndarray]],
                                                             list[int], list[int]]:
    """The batch's observations as episode rows, with their episode ids and steps."""
    rows = [observation_to_arrays(obs) for obs in msg.observations]
    return (rows, [int(o.episode_id) for o in msg.observations],
            [int(o.step) for o in msg.observations])


def make_action_batch(actions: np.ndarray, *, episode_ids: list[int], steps: list[int],
                      stamp: Time, policy_version: int = 0, first_env: int = 0) -> ActionBatch:
    """One Action per row of `actions` [N, action_dim], answering (episode_ids[i], steps[i])
    of the batch whose first env is `first_env`."""
    msg = ActionBatch()
    msg.header.stamp = stamp
    msg.first_env = first_env
    msg.actions = [make_action(values, episode_id=episode_id, step=step, stamp=stamp,
                               policy_version=policy_version)
                   for values, episode_id, step in zip(actions, episode_ids, steps)]
    return msg


# --- spec ------------------------------------------------------------------------------------

_SPEC_SEQUENCES = ("action_low", "action_high", "camera_names", "state_names", "joint_names",
                   "joint_lower", "joint_upper")


def spec_to_msg(spec: RobotSpec) -> RobotSpecMsg:
    msg = RobotSpecMsg()
    for key, value in spec.to_dict().items():
        setattr(msg, key, list(value) if key in _SPEC_SEQUENCES else value)
    return msg


def msg_to_spec(msg: RobotSpecMsg) -> RobotSpec:
    data = {}
    for key in RobotSpecMsg.get_fields_and_field_types():
        value = getattr(msg, key)
        data[key] = tuple(float(v) if isinstance(v, float) else v for v in value) \
            if key in _SPEC_SEQUENCES else value
    return RobotSpec.from_dict(data)
