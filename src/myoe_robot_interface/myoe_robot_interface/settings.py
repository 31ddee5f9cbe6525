"""Settings as dataclass fields that carry their own description (no ROS here).

A loop without ROS (the agent's actor and learner loops, the replay store, a driver's episode
machine, the sim bridge) takes its settings as a frozen dataclass whose fields are made with
`setting(default, doc)`; the node that runs it declares one ROS parameter per field, of the
field's name, default, description and range (`params.declare_settings`), so the parameters and
what the loop reads are one list.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def setting(default: Any, doc: str, low: float | None = None, high: float | None = None,
            items: type | None = None) -> Any:
    """A dataclass field with a default, a one-line description and, for a number, the bounds
    of its values (inclusive; the node declares them as the parameter's range). A tuple
    default is an array parameter of `items` (float or str)."""
    return dataclasses.field(default=default,
                             metadata={"doc": doc, "range": (low, high), "items": items})


@dataclasses.dataclass(frozen=True)
class Described:
    """What a node declares for one settings field."""

    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    items: type | None = None


def describe(cls: type) -> dict[str, Described]:
    """{field name: Described} of the `setting` fields of a settings dataclass, in field order
    (a field made otherwise, e.g. a nested settings dataclass, is not a parameter)."""
    return {f.name: Described(f.default, f.metadata["doc"], *f.metadata["range"],
                              f.metadata["items"])
            for f in dataclasses.fields(cls) if "doc" in f.metadata}
