"""Agent checkpoints: one safetensors file (tensors only, so loading never runs code) whose
string header holds the config, the robot spec and the counters as JSON.

Tensors: "model/<name>" (parameters and buffers), "optim/<param>/<key>" (optimiser state per
named parameter), "rng/<name>" (generator states). Writes are atomic (temp file + rename).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file

FORMAT = "myoe-agent-checkpoint-1"


class CheckpointError(ValueError):
    """A checkpoint is unreadable, of another format, or does not fit the agent."""


def write(path: str | os.PathLike, tensors: dict[str, torch.Tensor],
          meta: dict[str, Any]) -> None:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    header = {"format": FORMAT, "meta": json.dumps(meta, sort_keys=True)}
    save_file({k: v.detach().to("cpu").contiguous() for k, v in tensors.items()}, str(tmp),
              metadata=header)
    os.replace(tmp, path)


def read(path: str | os.PathLike) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        with safe_open(str(path), framework="pt", device="cpu") as f:
            header = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError) as err:
        raise CheckpointError(f"{path}: not a readable checkpoint ({err})") from None
    if header.get("format") != FORMAT:
        raise CheckpointError(f"{path}: format {header.get('format')!r}, expected {FORMAT!r}")
    return tensors, json.loads(header["meta"])


def optimizer_tensors(optimizer: torch.optim.Optimizer,
                      names: list[str]) -> dict[str, torch.Tensor]:
    """The optimiser's per-parameter state keyed by parameter name (names in param order)."""
    out: dict[str, torch.Tensor] = {}
    state = optimizer.state_dict()["state"]
    for index, values in state.items():
        for key, value in values.items():
            value = value if torch.is_tensor(value) else torch.tensor(value)
            out[f"optim/{names[index]}/{key}"] = value
    return out


def load_optimizer(optimizer: torch.optim.Optimizer, names: list[str],
                   tensors: dict[str, torch.Tensor]) -> None:
    """Inverse of optimizer_tensors; raises CheckpointError on unknown parameter names."""
    index = {name: i for i, name in enumerate(names)}
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if not key.startswith("optim/"):
            continue
        name, _, field = key[len("optim/"):].rpartition("/")
        if name not in index:
            raise CheckpointError(f"optimiser state for unknown parameter {name!r}")
        state.setdefault(index[name], {})[field] = value
    saved = optimizer.state_dict()
    saved["state"] = state
    optimizer.load_state_dict(saved)
