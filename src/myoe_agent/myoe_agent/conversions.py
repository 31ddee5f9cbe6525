"""Conversions between myoe_msgs / sensor_msgs messages and the numpy arrays of myoe_agent.core.

Every node converts here and nowhere else. Tensors travel as raw bytes with a dtype and shape,
never pickled; readers check what arrives against what they expect.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from myoe_msgs.msg import Action, EpisodeChunk, NamedTensor, Observation
from myoe_msgs.msg import RobotSpec as RobotSpecMsg
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from myoe_agent.core.episode import Episode
from myoe_agent.core.spec import IMAGE_PREFIX, RobotSpec

# Only plain numeric dtypes cross the wire: no object arrays, nothing that runs code.
WIRE_DTYPES = frozenset({"float16", "bfloat16", "float32", "float64", "uint8", "int8", "int16",
                         "int32", "int64", "uint16", "uint32", "uint64", "bool"})


class ConversionError(ValueError):
    """A message does not carry what its contract says."""


# --- tensors ---------------------------------------------------------------------------------

def array_to_tensor(name: str, array: np.ndarray) -> NamedTensor:
    array = np.ascontiguousarray(array)
    dtype = array.dtype.name
    if dtype not in WIRE_DTYPES:
        raise ConversionError(f"tensor {name!r}: dtype {dtype} cannot be sent")
    msg = NamedTensor()
    msg.name = name
    msg.dtype = dtype
    msg.shape = [int(d) for d in array.shape]
    msg.data = array.astype(array.dtype.newbyteorder("<"), copy=False).tobytes()
    return msg


def tensor_to_array(msg: NamedTensor) -> np.ndarray:
    """Decode one NamedTensor, checking dtype and byte count against its shape."""
    if msg.dtype not in WIRE_DTYPES:
        raise ConversionError(f"tensor {msg.name!r}: dtype {msg.dtype!r} is not allowed")
    dtype = np.dtype(msg.dtype).newbyteorder("<")
    shape = tuple(int(d) for d in msg.shape)
    data = bytes(msg.data) if not isinstance(msg.data, (bytes, bytearray)) else msg.data
    expected = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if len(data) != expected:
        raise ConversionError(f"tensor {msg.name!r}: {len(data)} bytes for shape {shape} of "
                              f"{msg.dtype} (expected {expected})")
    return np.frombuffer(data, dtype=dtype).reshape(shape).astype(dtype.newbyteorder("="))


def arrays_to_tensors(arrays: Mapping[str, np.ndarray]) -> list[NamedTensor]:
    return [array_to_tensor(name, arrays[name]) for name in sorted(arrays)]


def tensors_to_arrays(tensors: Iterable[NamedTensor]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for msg in tensors:
        if msg.name in out:
            raise ConversionError(f"tensor {msg.name!r} appears twice")
        out[msg.name] = tensor_to_array(msg)
    return out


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


# --- episode chunks --------------------------------------------------------------------------

def episode_to_chunk(columns: Mapping[str, np.ndarray], *, source: str, episode_id: int,
                     chunk_index: int, is_final: bool, is_expert: bool = False,
                     mode: str = "train", stamp: Time | None = None) -> EpisodeChunk:
    msg = EpisodeChunk()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.source = source
    msg.episode_id = int(episode_id)
    msg.chunk_index = int(chunk_index)
    msg.is_final = bool(is_final)
    msg.is_expert = bool(is_expert)
    msg.mode = mode
    msg.columns = arrays_to_tensors(columns)
    return msg


def chunk_to_episode(msg: EpisodeChunk) -> Episode:
    return tensors_to_arrays(msg.columns)
