"""Settings as dataclass fields that carry their own description.

A loop in core/ (core.actor_loop, core.learner_loop) takes its settings as a frozen dataclass
whose fields are made with `setting(default, doc)`; the node that runs it declares one ROS
parameter per field, of the field's name, default and description (nodes/settings.py), so the
parameters and what the loop reads are one list.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def setting(default: Any, doc: str) -> Any:
    """A dataclass field with a default and a one-line description."""
    return dataclasses.field(default=default, metadata={"doc": doc})


def describe(cls: type) -> dict[str, tuple[Any, str]]:
    """{field name: (default, description)} of a settings dataclass, in field order."""
    return {f.name: (f.default, f.metadata.get("doc", "")) for f in dataclasses.fields(cls)}
