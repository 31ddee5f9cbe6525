"""A sweep YAML that names another as its `base:`: the grid a variant of a table runs.

  base: sweep_metaworld_100k.yaml     # a path beside this file, or a name in myoe_lab/config
  name: metaworld-100k-selfimit
  agents: [myoe, dreamer_bc]
  protocol:
    config_overrides: {behaviour.expert_mask: positive}

The variant's keys replace the base's, except `protocol`, merged key by key, and inside it
`config_overrides`, merged key by key when both are mappings: so a variant states only what it
changes, and a change to the base's grid reaches it. A base may have a base of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml


def merge_grid(base: dict[str, Any], variant: dict[str, Any]) -> dict[str, Any]:
    """The variant's grid on top of its base's (see the module docstring)."""
    merged = dict(base)
    for key, value in variant.items():
        if key == "protocol" and isinstance(value, dict) and isinstance(base.get(key), dict):
            protocol = dict(base[key])
            for pkey, pvalue in value.items():
                old = protocol.get(pkey)
                both_maps = isinstance(old, dict) and isinstance(pvalue, dict)
                if pkey == "config_overrides" and both_maps:
                    protocol[pkey] = {**old, **pvalue}
                else:
                    protocol[pkey] = pvalue
            merged[key] = protocol
        else:
            merged[key] = value
    return merged


def load_grid_yaml(path: Path, resolve: Callable[[str], Path],
                   _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The mapping of the grid YAML at `path`, its `base:` chain resolved. `resolve` finds a
    base not beside the file (sweep.resolve_config: a path or a name in myoe_lab/config)."""
    path = Path(path).resolve()
    if path in _seen:
        chain = " -> ".join(p.name for p in (*_seen, path))
        raise ValueError(f"sweep YAML bases form a cycle: {chain}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict) or "base" not in data:
        return data
    data = dict(data)
    name = str(data.pop("base"))
    beside = path.parent / name
    base_path = beside if beside.is_file() else resolve(name)
    return merge_grid(load_grid_yaml(base_path, resolve, (*_seen, path)), data)
