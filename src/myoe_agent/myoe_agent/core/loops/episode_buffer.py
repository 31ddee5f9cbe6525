"""Collects one robot's steps into episode columns (core.data.episode format), chunk by chunk.

The actor adds each observation row, then the action it answered with; `take_chunk` hands over
the rows collected so far (for long episodes, every `chunk_length` rows) and the episode's final
chunk once its last observation is in.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from myoe_agent.core.data.episode import FLAG_KEYS, EpisodeError, column_dtype, column_shapes
from myoe_robot_interface.spec import RobotSpec


class EpisodeBuffer:
    """Rows of the current episode; one observation row, then its action, repeatedly."""

    def __init__(self, spec: RobotSpec, chunk_length: int = 0) -> None:
        if chunk_length < 0:
            raise ValueError(f"chunk_length must be >= 0 (0: whole episodes), got {chunk_length}")
        self.spec = spec
        self.chunk_length = chunk_length
        self._shapes = column_shapes(spec)
        self._rows: list[dict[str, np.ndarray]] = []
        self.chunk_index = 0
        self.episode_return = 0.0
        self.succeeded = False
        self.length = 0  # rows in the whole episode so far
        self.active = False

    def add_observation(self, row: Mapping[str, np.ndarray]) -> None:
        """Append observation t (state/images/goal, reward, flags). A row with is_first starts a
        new episode; anything else must continue the current one."""
        if row["is_first"]:
            self._rows, self.chunk_index, self.length = [], 0, 0
            self.episode_return, self.succeeded, self.active = 0.0, False, True
        elif not self.active:
            raise EpisodeError("observation without is_first while no episode is running")
        if self._rows and "action" not in self._rows[-1]:
            raise EpisodeError("two observations in a row without an action between them")
        clean = {}
        for key, shape in self._shapes.items():
            if key == "action":
                continue
            if key not in row:
                raise EpisodeError(f"observation lacks {key!r}")
            value = np.asarray(row[key], dtype=column_dtype(key))
            if value.shape != shape:
                raise EpisodeError(f"{key!r} has shape {value.shape}, the robot's spec says "
                                   f"{shape}")
            clean[key] = value
        self._rows.append(clean)
        self.length += 1
        if not row["is_first"]:
            self.episode_return += float(row["reward"])
        self.succeeded = self.succeeded or bool(row["success"])
        if row["is_last"]:
            self._rows[-1]["action"] = np.zeros(self.spec.action_dim, np.float32)

    def add_action(self, action: np.ndarray) -> None:
        if not self._rows or "action" in self._rows[-1]:
            raise EpisodeError("an action needs an observation to answer")
        self._rows[-1]["action"] = np.asarray(action, np.float32).reshape(self.spec.action_dim)

    @property
    def done(self) -> bool:
        return bool(self._rows) and bool(self._rows[-1]["is_last"])

    def chunk_ready(self) -> bool:
        """True when the episode is complete, or a full chunk of answered rows is waiting."""
        if self.done:
            return True
        answered = len(self._rows) - (0 if not self._rows or "action" in self._rows[-1] else 1)
        return self.chunk_length > 0 and answered >= self.chunk_length

    def take_chunk(self) -> tuple[dict[str, np.ndarray], int, bool]:
        """(columns, chunk_index, is_final) of the rows ready now; they leave the buffer."""
        if not self.chunk_ready():
            raise EpisodeError("no chunk is ready")
        final = self.done
        count = len(self._rows) if final else self.chunk_length
        rows, self._rows = self._rows[:count], self._rows[count:]
        columns = {key: np.stack([r[key] for r in rows]) for key in self._shapes}
        for key in FLAG_KEYS:
            columns[key] = columns[key].astype(bool)
        index = self.chunk_index
        self.chunk_index += 1
        if final:
            self.active = False
        return columns, index, final
