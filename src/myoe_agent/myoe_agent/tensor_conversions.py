"""Conversions between the learning graph's messages (myoe_msgs NamedTensor, EpisodeChunk) and
the numpy arrays of myoe_agent.core.

Tensors travel as raw bytes with a dtype and shape, never pickled; readers check what arrives
against what they expect. (Observation, Action, Image and RobotSpec: `myoe_robot_interface.
conversions`, whose ConversionError these raise too.)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
from builtin_interfaces.msg import Time
from myoe_msgs.msg import EpisodeChunk, NamedTensor

from myoe_agent.core.data.episode import Episode
from myoe_robot_interface.conversions import ConversionError

# Only plain numeric dtypes cross the wire: no object arrays, nothing that runs code.
WIRE_DTYPES = frozenset({"float16", "bfloat16", "float32", "float64", "uint8", "int8", "int16",
                         "int32", "int64", "uint16", "uint32", "uint64", "bool"})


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
