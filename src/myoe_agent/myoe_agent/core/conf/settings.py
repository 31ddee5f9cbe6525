"""Settings as dataclass fields that carry their own description.

A loop in core/ (core.loops.actor_loop, core.loops.learner_loop) takes its settings as a frozen
dataclass whose fields are made with `setting(default, doc)`; the node that runs it declares one
ROS parameter per field, of the field's name, default and description (nodes/settings.py), so the
parameters and what the loop reads are one list.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def setting(default: Any, doc: str, low: float | None = None, high: float | None = None) -> Any:
    """A dataclass field with a default, a one-line description and, for a number, the bounds
    of its values (inclusive; the node declares them as the parameter's range)."""
    return dataclasses.field(default=default, metadata={"doc": doc, "range": (low, high)})


@dataclasses.dataclass(frozen=True)
class Described:
    """What a node declares for one settings field."""

    default: Any
    doc: str
    low: float | None = None
    high: float | None = None


def describe(cls: type) -> dict[str, Described]:
    """{field name: Described} of the `setting` fields of a settings dataclass, in field order
    (a field made otherwise, e.g. a nested settings dataclass, is not a parameter)."""
    return {f.name: Described(f.default, f.metadata["doc"], *f.metadata["range"])
            for f in dataclasses.fields(cls) if "doc" in f.metadata}
