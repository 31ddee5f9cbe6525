"""Policy weights as bytes for the wire: safetensors plus a sha256 checksum.

Any node on a DDS domain can publish, so the actor treats every weights message as untrusted:
safetensors cannot run code when decoded, the checksum catches a damaged payload, and the
agent checks names, shapes and dtypes against its own model before it swaps anything in.
"""

from __future__ import annotations

import hashlib

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

FORMAT = "safetensors"


class WeightsError(ValueError):
    """A weights payload is damaged, of another format, or of another config."""


def checksum(payload: bytes) -> str:
    return hashlib.sha256(payload).hexdigest()


def encode(tensors: dict[str, torch.Tensor]) -> tuple[bytes, str]:
    """Serialise CPU copies of `tensors`; returns (payload, sha256 hex digest)."""
    payload = st_save({k: v.detach().to("cpu").contiguous() for k, v in tensors.items()})
    return payload, checksum(payload)


def decode(payload: bytes, expected_checksum: str, fmt: str = FORMAT) -> dict[str, torch.Tensor]:
    """Check format and checksum, then decode; raises WeightsError naming what is wrong."""
    if fmt != FORMAT:
        raise WeightsError(f"weights format {fmt!r} is not supported (only {FORMAT!r})")
    actual = checksum(payload)
    if actual != expected_checksum:
        raise WeightsError(f"weights checksum mismatch: payload hashes to {actual[:12]}..., "
                           f"message says {expected_checksum[:12]}...")
    try:
        return st_load(payload)
    except (SafetensorError, ValueError) as err:
        raise WeightsError(f"weights payload is not valid safetensors: {err}") from None
