"""PincherX-100 block picking (the paper's task): the state is the joints' positions and
velocities; success comes from outside (a person with `success_key`, or a detector node),
through `signal()`; the reward is sparse (success - 1)."""

from __future__ import annotations

import threading

import numpy as np

from myoe_robot_interface.hardware.backend import HardwareTask, JointReading


class BlockPickingTask(HardwareTask):
    """Success is the latest signal received in this episode (reset clears it)."""

    def __init__(self, joint_names: tuple[str, ...], name: str = "block_picking") -> None:
        self.name = name
        self.goal_description = "pick up the block and lift it"
        self.state_names = tuple(f"{j}.position" for j in joint_names) + tuple(
            f"{j}.velocity" for j in joint_names)
        self._success = False
        self._lock = threading.Lock()

    def reset(self, rng: np.random.Generator) -> None:
        with self._lock:
            self._success = False

    def signal(self, success: bool) -> None:
        with self._lock:
            self._success = bool(success)

    def state(self, reading: JointReading) -> np.ndarray:
        return np.concatenate([reading.position, reading.velocity]).astype(np.float32)

    def success(self, reading: JointReading) -> bool:
        with self._lock:
            return self._success
