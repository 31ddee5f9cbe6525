"""The episode state machine of a hardware driver, without ROS: its phases and what moves between
them, the control tick, incoming actions, teach mode, e-stop and torque, serial errors and the
fault. The node (`hardware_node.HardwareNode`) calls it from its timers, subscription and
services, and publishes what it hands to its outputs; the motions between episodes (reset,
sleep, shutdown) are `reset_sequence.ResetSequence`. The backend, the action gate (the safety
layer), the outputs, the logger (rclpy's signature: info/warn/error(text, **kwargs)) and the
clock are passed in, so tests drive it with fakes.

An action is written when it arrives (`on_action`) through the safety layer (clamped to the
limits, and to the step limit around the last tick's reading), so the next observation shows
it, as a lockstep simulation's does. Every tick (`on_control_tick`): read the joints; write the
newest action again (the step limit around this reading; hold once the watchdog expires); in a
running episode, publish the observation with the step advanced by one. Actions are absolute
joint position targets in radians. The episode ends (is_last) at max_episode_steps, or on
success (is_terminal).

Failures are events, logged with the joints concerned: a servo's hardware error (the episode
ends as a failure, the other joints hold where they are); a serial error (counted; a lost link
or max_consecutive_errors in a row: FAULT, the episode ends, nothing is commanded until a
restart); e-stop or torque off (the episode ends, nothing is commanded until torque_enable).

Teach mode (`EpisodeSettings.teach`): torque off, a person moves the arm; each observation
completes the recovered actions of earlier steps (the joint position observed
`teach_lookahead_steps` ticks later, as the position target), handed to
`outputs.publish_demo_action`. Actions are ignored and nothing is commanded while teaching.
"""

from __future__ import annotations

import collections
import dataclasses
import enum
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from myoe_robot_interface.hardware.backend import (
    HardwareTask,
    JointReading,
    RobotBackend,
    SerialFault,
)
from myoe_robot_interface.hardware.lost_joints import LostJoints
from myoe_robot_interface.hardware.motion import RecoveredActions
from myoe_robot_interface.hardware.safety import ActionGate
from myoe_robot_interface.settings import setting

COUNTERS = ("steps", "episodes", "rejected_actions", "stale_actions", "late_actions",
            "serial_errors")


class Phase(enum.Enum):
    IDLE = "idle"              # no episode yet: holding, waiting for reset
    RUNNING = "running"        # an episode: observations at the control rate
    DONE = "done"              # the episode ended (is_last sent): holding, waiting for reset
    TORQUE_OFF = "torque_off"  # e-stop or torque_enable false: nothing is commanded
    FAULT = "fault"            # the serial link failed: nothing works until a restart


MODES = ("control", "teach")
SHUTDOWN_MODES = ("hold", "sleep", "torque_off")


@dataclasses.dataclass(frozen=True)
class EpisodeSettings:
    """The node parameters the machine and the reset sequence use."""

    max_episode_steps: int = setting(100, "actions per episode; the observation at this step "
                                     "has is_last", low=1)
    end_on_success: bool = setting(True, "end the episode (is_terminal) at the first success")
    mode: str = setting("control", "control (actions drive the arm) or teach (torque off, a "
                        "person moves the arm, recovered actions are published)")
    teach_lookahead_steps: int = setting(1, "teach: the action of step t is the position "
                                         "observed at t + this", low=1)
    reboot_on_reset: bool = setting(False, "a reset first reboots the servos that report a "
                                    "hardware error (overload, overheating, voltage); false: "
                                    "it is refused until reboot_servo was called")
    max_consecutive_errors: int = setting(5, "serial errors in a row (each after its retries) "
                                          "before the driver faults", low=1)
    reset_speed_rad_s: float = setting(0.5, "joint speed of reset and sleep motions", low=1e-6)
    reset_tolerance_rad: float = setting(0.05, "a pose is reached when every joint is this "
                                         "close", low=1e-6)
    reset_timeout_s: float = setting(20.0, "give up a reset motion after this", low=1e-6)
    shutdown_mode: str = setting("hold", "on shutdown: hold (torque stays on), sleep (go to "
                                 "the sleep pose, then torque off) or torque_off")
    rearm_after_reads: int = setting(10, "re-arm lost joints (a servo unplugged) once they "
                                     "answered this many reads in a row (0: only the rearm "
                                     "service)", low=0)

    def __post_init__(self) -> None:
        for name, allowed in (("mode", MODES), ("shutdown_mode", SHUTDOWN_MODES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")

    @property
    def teach(self) -> bool:
        return self.mode == "teach"


class Outputs(Protocol):
    """Where the machine's results go: the node publishes them, tests keep them."""

    def publish_joint_state(self, reading: JointReading) -> None: ...

    def publish_observation(self, obs: dict[str, Any], episode_id: int, step: int) -> Any:
        """Publish `obs` (state, goal, reward and flags); what it returns, a reset returns."""

    def publish_demo_action(self, target: np.ndarray, episode_id: int, step: int) -> None: ...

    def publish_diagnostics(self) -> None: ...


class MonotonicClock:
    """The clock the machine reads and the motions sleep on (seconds); tests pass a fake."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(seconds)


class EpisodeMachine:
    """The phase, the episode (id, step, counters) and the last joint reading of one arm.

    Thread-safe as the node uses it: ticks, resets and motions hold `lock`; e-stop and torque
    calls may come from another thread during a motion, which `stop_motion` ends."""

    def __init__(self, backend: RobotBackend, task: HardwareTask, gate: ActionGate,
                 settings: EpisodeSettings, outputs: Outputs, log: Any,
                 clock: MonotonicClock | None = None, episode_id: int | None = None) -> None:
        self.backend, self.task, self.gate, self.settings = backend, task, gate, settings
        self.outputs, self.log, self.clock = outputs, log, clock or MonotonicClock()
        self.teach = settings.teach
        self.phase = Phase.IDLE
        self.fault_message = ""
        # ms since the epoch: unique per run
        self.episode_id = time.time_ns() // 1_000_000 if episode_id is None else episode_id
        self.step = 0
        self.counts = collections.Counter({k: 0 for k in COUNTERS})
        self.errors_in_a_row = 0
        self.servo_faults: dict[int, str] = {}
        self.lock = threading.RLock()  # episode state: ticks vs e-stop vs reset
        self.stop_motion = threading.Event()
        self.recovered = RecoveredActions(gate.limiter, settings.teach_lookahead_steps)
        self.lost_joints = LostJoints(self)
        self.last_reading: JointReading = backend.read()
        self.hold(self.last_reading.position)
        if self.teach:
            backend.set_torque(False)

    def hold(self, position: np.ndarray) -> None:
        """Forget the actions so far; command `position` until the next one arrives."""
        self.gate.start(self.clock.now(), position)

    # --- the control loop --------------------------------------------------------------------

    def on_control_tick(self) -> None:
        if self.phase is Phase.FAULT:
            return
        with self.lock:
            ok, read = self.io(self.backend.read)
            if not ok:
                return
            self.last_reading = reading = self.lost_joints.filled(read)
            self.outputs.publish_joint_state(read)  # a lost joint as NaN (lost_joints)
            self.lost_joints.update(read)
            if self.phase in (Phase.TORQUE_OFF, Phase.FAULT):
                return
            faults = self.backend.servo_faults()
            if faults != self.servo_faults:
                self._on_servo_faults(faults)
            if not self.teach and not self._command(reading):
                return
            self.errors_in_a_row = 0
            if self.phase is Phase.RUNNING:
                self._advance(reading)

    def _command(self, reading: JointReading) -> bool:
        """Write the gate's target for `reading` (the newest action, or the hold); False after a
        serial error."""
        return self.io(self.backend.write, self.gate.command(reading.position,
                                                             self.clock.now()))[0]

    def _advance(self, reading: JointReading) -> None:
        """One step of the running episode: the observation (and, teaching, the recovered
        actions it completes)."""
        self.step += 1
        success = bool(self.task.success(reading))
        terminal = success and self.settings.end_on_success
        last = terminal or self.step >= self.settings.max_episode_steps
        if self.teach:
            self._hand_out_recovered_actions(reading, last)
        self._observe(reading, success=success, last=last, terminal=terminal)
        if last:
            self._finish()

    def _observe(self, reading: JointReading, *, success: bool = False, last: bool = False,
                 terminal: bool = False, first: bool = False) -> Any:
        obs = {"state": self.task.state(reading), "goal": self.task.goal(),
               "reward": 0.0 if first else self.task.reward(reading, success),
               "success": success, "is_first": first, "is_last": last, "is_terminal": terminal}
        published = self.outputs.publish_observation(obs, self.episode_id, self.step)
        self.counts["steps"] += 0 if first else 1
        return published

    def _hand_out_recovered_actions(self, reading: JointReading, last: bool) -> None:
        for step, target in self.recovered.observe(self.step, reading.position, last):
            self.outputs.publish_demo_action(target, self.episode_id, step)

    def _on_servo_faults(self, faults: dict[int, str]) -> None:
        """A servo reported a hardware error (its torque is off): log the joint and the cause,
        end a running episode as a failure, hold the other joints where they are."""
        for servo_id, what in faults.items():
            if self.servo_faults.get(servo_id) != what:
                self.log.error(
                    f"hardware error on {what}: its torque is off; the other joints hold "
                    f"where they are; the next reset needs reboot_servo (servo_id {servo_id})"
                    + (", which it does itself (reboot_on_reset)"
                       if self.settings.reboot_on_reset else ""))
        for servo_id in set(self.servo_faults) - set(faults):
            self.log.info(f"hardware error cleared: {self.servo_faults[servo_id]}")
        self.servo_faults = dict(faults)
        if faults:
            self.end_running_episode("hardware error: " + "; ".join(faults.values()),
                                     failed=True)
            self.hold(self.last_reading.position)
        self.outputs.publish_diagnostics()

    # --- episodes ----------------------------------------------------------------------------

    def start_episode(self, rng: np.random.Generator) -> Any:
        """The next episode, from where the arm is: RUNNING, step 0, the first observation
        handed out and returned (teaching: the torque goes off again)."""
        with self.lock:
            if self.teach:
                self.io(self.backend.set_torque, False)
            self.task.reset(rng)
            self.episode_id += 1
            self.step = 0
            self.recovered.start()
            self.hold(self.last_reading.position)
            self.phase = Phase.RUNNING
            return self._observe(self.last_reading, first=True)

    def _finish(self) -> None:
        self.phase = Phase.DONE
        self.counts["episodes"] += 1
        self.hold(self.last_reading.position)

    def end_running_episode(self, why: str, failed: bool = False) -> None:
        """Close a running episode with one more observation marked is_last (truncated; not a
        success when `failed`)."""
        with self.lock:
            if self.phase is not Phase.RUNNING:
                return
            self.step += 1
            if self.teach:
                self._hand_out_recovered_actions(self.last_reading, True)
            success = not failed and bool(self.task.success(self.last_reading))
            self._observe(self.last_reading, success=success, last=True)
            self._finish()
            self.log.info(f"episode {self.episode_id} ended at step {self.step}: {why}")

    # --- actions -----------------------------------------------------------------------------

    def on_action(self, episode_id: int, step: int, values: Callable[[], np.ndarray]) -> None:
        """An action that answers observation (`episode_id`, `step`): `values()` gives its joint
        targets, or raises ValueError for a malformed message. Written at once (from the next
        tick on where a tick or motion holds the machine for half a period); ignored while
        teaching, stale outside this episode, rejected (counted, logged) when malformed."""
        if self.teach:
            return  # our own recovered actions, or someone else's: the person drives
        locked = self.lock.acquire(timeout=self.gate.limiter.period_s / 2)
        try:
            if self.phase is not Phase.RUNNING or episode_id != self.episode_id:
                self.counts["stale_actions"] += 1  # no episode, or another one's
                return
            try:
                self.gate.accept(values(), self.clock.now())
                self.counts["late_actions"] += int(step < self.step)  # applied all the same
            except ValueError as err:  # ConversionError, UnsafeActionError
                self.counts["rejected_actions"] += 1
                self.log.error(f"action for step {step} rejected, not applied: {err}",
                               throttle_duration_sec=1.0)
                return
            if locked:
                self._command(self.last_reading)
        finally:
            if locked:
                self.lock.release()

    # --- e-stop and torque -------------------------------------------------------------------

    def estop(self) -> tuple[bool, str]:
        self.log.error("E-STOP: torque off")
        return self.torque_off("e-stop")

    def torque_off(self, why: str) -> tuple[bool, str]:
        """Torque off at once, a motion in progress stopped, the episode ended: TORQUE_OFF
        (unless in FAULT)."""
        self.stop_motion.set()  # a reset or sleep motion stops at its next period
        try:
            self.backend.set_torque(False)
            ok, message = True, f"torque off ({why}); torque_enable true re-arms"
        except SerialFault as err:
            ok, message = False, f"torque off failed: {err}"
        self.end_running_episode(why)
        if self.phase is not Phase.FAULT:
            self.phase = Phase.TORQUE_OFF
        self.outputs.publish_diagnostics()
        return ok, message

    def torque_enable(self) -> tuple[bool, str]:
        """Torque on, holding where the arm is; TORQUE_OFF becomes IDLE. Refused in FAULT."""
        if self.phase is Phase.FAULT:
            return False, self.refusal()
        with self.lock:
            ok, _ = self.io(self.backend.set_torque, True)
            if ok:
                self.stop_motion.clear()
                self.hold(self.last_reading.position)
                self.phase = Phase.IDLE if self.phase is Phase.TORQUE_OFF else self.phase
        return ok, "torque on, holding" if ok else f"torque on failed: {self.fault_message}"

    def refusal(self) -> str:
        """Why a reset or a motion must not start now ('' when it may)."""
        if self.phase is Phase.FAULT:
            return (f"the driver is in a fault state: {self.fault_message}; fix the link and "
                    "restart the driver")
        if self.phase is Phase.TORQUE_OFF:
            return "torque is off (e-stop): call torque_enable with data=true first"
        if self.lost_joints.lost:
            return f"lost {self.lost_joints.names(self.lost_joints.lost)}: re-arm them first"
        return ""

    # --- serial errors -----------------------------------------------------------------------

    def io(self, call: Callable, *args) -> tuple[bool, Any]:
        """Run one backend call; a SerialFault is logged with its servo, counted, published as
        a diagnostic, and after a lost link or too many in a row puts the machine in FAULT.
        Returns (True, the call's result) or (False, None) after a fault."""
        try:
            return True, call(*args)
        except SerialFault as err:
            self.counts["serial_errors"] += 1
            self.errors_in_a_row += 1
            where = self.backend.servo_name(err.servo_id) if err.servo_id is not None \
                else self.backend.port
            self.log.error(f"serial error ({where}): {err}", throttle_duration_sec=1.0)
            self.fault_message = str(err)
            if err.link_lost or self.errors_in_a_row >= self.settings.max_consecutive_errors:
                self._enter_fault(err)
            self.outputs.publish_diagnostics()
            return False, None

    def _enter_fault(self, err: SerialFault) -> None:
        if self.phase is Phase.FAULT:
            return
        self.end_running_episode(f"serial fault: {err}")
        self.phase = Phase.FAULT
        self.stop_motion.set()
        self.log.error(
            f"FAULT on {self.backend.port}: {err}. Commands stopped; the arm holds its last "
            "target if it still has power. Check the USB cable, the adapter and the arm's power "
            "supply, then restart the driver.")
        try:  # a partly working bus still takes the hold
            self.backend.write(self.last_reading.position)
        except SerialFault:
            pass

    # --- what diagnostics and stats report ---------------------------------------------------

    def health(self) -> tuple[str, str]:
        """The diagnostic level ("ok" | "warn" | "error") and message: the phase's, else the
        arm's, else the serial errors', else a running episode's hold."""
        level, message = {Phase.FAULT: ("error", self.fault_message),
                          Phase.TORQUE_OFF: ("warn", "torque off (e-stop)")}.get(
            self.phase, ("ok", self.phase.value))
        arm_level, arm_message = self.backend.health()
        if level == "ok" and arm_level != "ok":
            level, message = arm_level, arm_message
        elif level == "ok" and self.errors_in_a_row:
            level, message = "warn", f"serial errors: {self.fault_message}"
        elif level == "ok" and self.phase is Phase.RUNNING and self.gate.holding:
            message = "running, holding (no fresh action)"
        return level, message

    def counters(self) -> dict[str, int]:
        """The stats service's counters: the episode, the machine's, the gate's, the arm's."""
        values = {"episode_id": self.episode_id, "episode_step": self.step}
        for extra in (self.counts, self.gate.counts, self.backend.stats):
            values.update(extra)
        return values

    def diagnostic_values(self) -> dict[str, object]:
        return dict(self.backend.info(), phase=self.phase.value, **self.counters())
