"""A sweep YAML that names another as its `base:`: the grid a variant of a table runs.

  base: sweep_metaworld_100k.yaml     # a path beside this file, or a name in myoe_lab/config
  name: metaworld-100k-selfimit
  agents: [myoe, dreamer_bc]
  protocol:
    config_overrides: {behaviour.expert_mask: positive}

The variant's keys replace the base's, except mappings (`protocol`, and inside it a mapping
`config_overrides`), which merge key by key: so a variant states only what it changes, and a
change to the base's grid reaches it. A base may have a base of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml


def merge_grid(base: dict[str, Any], variant: dict[str, Any]) -> dict[str, Any]:
    """The variant's grid on top of its base's: a mapping in both merges key by key, any
    other value of the variant replaces the base's."""
    merged = dict(base)
    for key, value in variant.items():
        old = merged.get(key)
        both_maps = isinstance(old, dict) and isinstance(value, dict)
        merged[key] = merge_grid(old, value) if both_maps else value
    return merged


def load_grid_yaml(path: Path, resolve: Callable[[str], Path],
                   _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The mapping of the grid YAML at `path`, its `base:` chain resolved. `resolve` finds a
    base not beside the file (sweep_grid.resolve_config: a path or a name in myoe_lab/config)."""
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
