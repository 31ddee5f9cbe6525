"""Named parts of a state vector, by the RobotSpec's state_names ("cube_pos_0", ...)."""

from __future__ import annotations

import numpy as np

from myoe_robot_interface.spec import RobotSpec


def _base_name(name: str) -> str:
    head, _, tail = name.rpartition("_")
    return head if head and tail.isdigit() else name


class StateReader:
    """Looks up an observable ("cube_pos") in a state vector named by `spec.state_names`."""

    def __init__(self, spec: RobotSpec, required: tuple[str, ...] = ()) -> None:
        if not spec.state_names or len(spec.state_names) != spec.state_dim:
            raise ValueError(f"{spec.robot}/{spec.task}: the expert needs the named state "
                             f"vector (state_dim {spec.state_dim}, {len(spec.state_names)} "
                             "names); is use_state off?")
        self._index: dict[str, list[int]] = {}
        for i, name in enumerate(spec.state_names):
            self._index.setdefault(_base_name(name), []).append(i)
        missing = [key for key in required if key not in self._index]
        if missing:
            raise ValueError(f"{spec.robot}/{spec.task}: the state lacks {missing}")

    def get(self, state: np.ndarray, key: str) -> np.ndarray:
        return np.asarray(state, np.float64)[self._index[key]]
