"""The motions a hardware driver makes between episodes, without ROS: the reset sequence (refuse
or reboot failed servos, end the running episode, move to the reset pose at a safe speed, start
the next episode), the move to the sleep pose, and the clean stop on shutdown. Each drives the
`episode_phases.EpisodeMachine` it is given, through its lock, its serial error handling and
its clock.

A refused or failed reset or sleep motion is logged and answered with why; the arm then holds
the position measured when it gave up, never an older target. A servo's hardware error refuses
the next reset until the servo is recovered, or the reset recovers it itself
(reboot_on_reset). A sleep pose not reached on shutdown leaves the torque on, holding where
the arm is: off anywhere else the PX100 falls.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from myoe_robot_interface.hardware import motion
from myoe_robot_interface.hardware.backend import JointReading
from myoe_robot_interface.hardware.episode_phases import EpisodeMachine, Phase


@dataclasses.dataclass
class ResetAnswer:
    success: bool
    message: str
    observation: Any = None  # the first observation, as the machine's outputs returned it


class ResetSequence:
    """reset, go_to_sleep and shutdown of one arm; `sleep_pose()` is looked up when needed
    (a robot config without one refuses only the motions that need it)."""

    def __init__(self, machine: EpisodeMachine, reset_pose: np.ndarray,
                 sleep_pose: Callable[[], np.ndarray]) -> None:
        self.machine, self.reset_pose, self.sleep_pose = machine, reset_pose, sleep_pose
        self.rng = np.random.default_rng()
        self.moving = threading.Lock()  # held by the one motion under way
        self.stopped_by = "e-stop"  # what a stopped motion says stopped it

    def reset(self, seed: int = -1) -> ResetAnswer:
        """End the running episode, move to the reset pose, start the next one (`seed` >= 0
        reseeds the task's random goals)."""
        m = self.machine
        refusal = m.refusal() or self._recover_servos()
        if refusal:
            m.log.error(f"reset refused: {refusal}")
            return ResetAnswer(False, refusal)
        m.end_running_episode("reset requested")
        if seed >= 0:
            self.rng = np.random.default_rng(seed)
        error = self.move_to(self.reset_pose, "the reset pose")
        if error:
            m.log.error(f"reset failed: {error}; holding where the arm is")
            return ResetAnswer(False, error)
        observation = m.start_episode(self.rng)
        return ResetAnswer(True, f"episode {m.episode_id} started", observation)

    def _recover_servos(self) -> str:
        """'' when no servo reports a hardware error (after rebooting them, with
        reboot_on_reset), else why a reset must wait."""
        m = self.machine
        faults = m.backend.servo_faults()
        if faults and m.settings.reboot_on_reset:
            for servo_id, what in faults.items():
                m.log.warn(f"reset: rebooting {what} (reboot_on_reset)")
                try:
                    ok = m.io(m.backend.recover, servo_id)[0]
                except (NotImplementedError, ValueError) as err:
                    return f"{what}; it cannot be recovered: {err}"
                if not ok:
                    return f"rebooting {what} failed: {m.fault_message}"
            with m.lock:
                ok, reading = m.io(m.backend.read)
            if ok:
                m.last_reading = reading
            faults = m.backend.servo_faults()
        if not faults:
            return ""
        return ("hardware error on " + "; ".join(faults.values()) + ": its torque is off; call "
                + ", ".join(f"reboot_servo (servo_id {i})" for i in faults)
                + " first, or set reboot_on_reset:=true")

    def go_to_sleep(self) -> tuple[bool, str]:
        m = self.machine
        refusal = m.refusal()
        if refusal:
            m.log.error(f"go_to_sleep refused: {refusal}")
            return False, refusal
        m.end_running_episode("going to the sleep pose")
        error = self.move_to(self.sleep_pose(), "the sleep pose")
        if error:
            m.log.error(f"go_to_sleep failed: {error}; holding where the arm is")
        return not error, error or "at the sleep pose"

    def shutdown(self) -> None:
        """Clean stop from any state: the motion under way (a reset, a sleep) ends at its next
        period, the episode ends, then what shutdown_mode says (hold, sleep then torque off,
        torque_off), the sleep move with its full time. A sleep pose not reached leaves the
        torque on, and says so; a fault or torque off moves nothing."""
        m = self.machine
        self.stopped_by = "shutdown"
        m.stop_motion.set()
        with self.moving:  # the motion under way has returned
            if m.phase is not Phase.TORQUE_OFF:  # (an e-stop's stop stays until torque_enable)
                m.stop_motion.clear()
        m.end_running_episode("shutdown")
        mode = m.settings.shutdown_mode
        if m.phase is Phase.FAULT:
            m.log.error(f"shutdown in FAULT ({m.fault_message}): nothing is commanded, so the "
                        "servos keep the torque they had and the arm is NOT at its sleep pose; "
                        "fix the link, start the driver again and stop it to reach the sleep "
                        "pose")
            return
        if m.phase is Phase.TORQUE_OFF or m.teach:
            return
        if m.lost_joints.lost and mode != "hold":  # a lost joint cannot be moved or seen
            m.log.error(f"shutdown with {m.lost_joints.names(m.lost_joints.lost)} lost: no "
                        "sleep move and torque stays ON on the others, holding where they are "
                        "(torque off would let the arm fall)")
            return
        error = self.move_to(self.sleep_pose(), "the sleep pose") if mode == "sleep" else ""
        if error:
            m.log.error(f"shutdown: {error}; torque stays ON: the arm holds where it is "
                        "(shutdown_mode torque_off turns it off)")
        elif mode in ("sleep", "torque_off"):
            m.io(m.backend.set_torque, False)

    def move_to(self, pose: np.ndarray, what: str) -> str:
        """Move to `pose` at reset_speed_rad_s; '' when there, else why not. Blocks, holding the
        machine's lock one period at a time; an e-stop stops it at the next period."""
        m, s = self.machine, self.machine.settings
        if m.teach and not m.io(m.backend.set_torque, True)[0]:
            return f"moving to {what} failed: {m.fault_message}"

        def seen(reading: JointReading) -> None:
            m.last_reading = reading
            m.outputs.publish_joint_state(reading)

        with self.moving:
            ok, error = m.io(lambda: motion.move_to(
                m.backend, m.gate.limiter, pose, speed=s.reset_speed_rad_s,
                tolerance=s.reset_tolerance_rad, timeout=s.reset_timeout_s, stop=m.stop_motion,
                lock=m.lock, on_reading=seen, clock=m.clock, stopped_by=lambda: self.stopped_by))
        if not ok or error:  # hold what was measured last, never the target before the motion
            m.hold(m.last_reading.position)
            return f"moving to {what} failed: {m.fault_message}" if not ok \
                else f"moving to {what}: {error}"
        m.hold(pose)
        return ""
