"""What a hardware driver node needs from an arm and from a task, without ROS.

A `RobotBackend` talks to one arm (serial protocol, servo I/O, retries); a `HardwareTask` turns
joint readings into the state vector, goal, success and reward of the robot interface. The node
(`hardware_node.HardwareNode`) runs the control loop around both, through its episode machine
(`episode_phases.EpisodeMachine`).
"""

from __future__ import annotations

import abc
import dataclasses
import time

import numpy as np

from myoe_robot_interface.hardware.safety import JointLimits


@dataclasses.dataclass
class JointReading:
    """One synchronous read of every joint: radians, rad/s, and effort in [-1, 1] (fraction of
    the servo's maximum; 0 where the arm does not report it)."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    stamp: float = dataclasses.field(default_factory=time.monotonic)
    #: joints (indices) the read could not reach, NaN in every array: a servo unplugged, or
    #: the whole arm silent; `back`: those of them that answer again, not re-armed yet
    lost: tuple[int, ...] = ()
    back: tuple[int, ...] = ()


class SerialFault(RuntimeError):
    """Communication with the arm failed after the allowed retries.

    `servo_id` names the servo that did not answer (None: the whole link); `link_lost` is True
    when the port itself is gone (unplugged adapter, closed pseudo-terminal), so retrying later
    cannot help and the driver must stop.
    """

    def __init__(self, message: str, servo_id: int | None = None,
                 link_lost: bool = False) -> None:
        super().__init__(message)
        self.servo_id = servo_id
        self.link_lost = link_lost


class RobotBackend(abc.ABC):
    """One arm. Methods raise SerialFault; the node never sees protocol details."""

    limits: JointLimits
    port: str
    #: counters for diagnostics: transactions, retries, errors, checksum failures
    stats: dict[str, int]
    #: called with a message on every failed attempt that will be retried
    on_retry = None

    @abc.abstractmethod
    def read(self) -> JointReading:
        """Positions, velocities and efforts of every joint, in `limits.names` order."""

    @abc.abstractmethod
    def write(self, targets: np.ndarray) -> None:
        """Send joint position targets (radians, already through the safety layer)."""

    @abc.abstractmethod
    def set_torque(self, enabled: bool) -> None:
        """Enable (hold the present position) or disable every motor's torque. Disabled torque
        is also the teaching mode: a person can move the arm by hand."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the port. Safe to call twice and after a lost link."""

    def info(self) -> dict[str, str]:
        """Facts for diagnostics (model, firmware, port settings)."""
        return {"port": self.port}

    def servo_name(self, servo_id: int) -> str:
        """How log messages name a servo."""
        return f"servo {servo_id}"

    def servo_faults(self) -> dict[int, str]:
        """Servos that report a hardware error of their own (overload, overheating, input
        voltage; their torque is off), as of the last `read`: servo ID -> 'joint (ID n):
        causes'. Empty on an arm that cannot tell."""
        return {}

    def recover(self, servo_id: int) -> None:
        """Clear a servo's hardware error (a reboot) and hold it where it is."""
        raise NotImplementedError(f"this arm cannot recover servo {servo_id} by itself")

    def rearm(self) -> list[int]:
        """Bring back the lost joints that answer again (a reading's `back`): their settings
        restored, the goal set to the present position first, then torque on where the arm had
        torque (no jump). Returns the joints re-armed; those still silent stay lost."""
        raise NotImplementedError("this arm cannot re-arm lost joints")

    def health(self) -> tuple[str, str]:
        """("ok" | "warn" | "error", message) about the arm itself, e.g. a servo's overload."""
        return "ok", ""

    def note_retry(self, message: str) -> None:
        self.stats["retries"] = self.stats.get("retries", 0) + 1
        if self.on_retry is not None:
            self.on_retry(message)


class HardwareTask(abc.ABC):
    """The task on a real arm: state vector, goal, success and reward from joint readings."""

    name: str
    goal_description: str
    state_names: tuple[str, ...]
    goal_dim: int = 0

    def reset(self, rng: np.random.Generator) -> None:  # noqa: B027 (optional hook)
        """A new episode starts (draw a new goal here, if the task has one)."""

    @abc.abstractmethod
    def state(self, reading: JointReading) -> np.ndarray:
        """The observation's state vector (float32, len(state_names))."""

    def goal(self) -> np.ndarray | None:
        """The observation's goal vector, or None."""
        return None

    @abc.abstractmethod
    def success(self, reading: JointReading) -> bool:
        """The task's success signal at this reading (not latched)."""

    def reward(self, reading: JointReading, success: bool) -> float:
        return sparse_reward(success)


def sparse_reward(success: bool) -> float:
    """The reference's sparse reward, success - 1: 0 at success, -1 otherwise."""
    return float(success) - 1.0
