"""The e-stop, torque and sleep services of a hardware node, and what it does with serial
errors: log them with the servo, count them, publish them on /diagnostics, and fault (stop
commanding, end the episode) after a lost link or too many in a row. A mixin of HardwareNode,
which owns the state these methods use (phase, backend, gate, publishers)."""

from __future__ import annotations

import enum
import time

from std_srvs.srv import SetBool, Trigger

from myoe_robot_interface.hardware import messages, robot_config
from myoe_robot_interface.hardware.backend import SerialFault


class Phase(enum.Enum):
    IDLE = "idle"              # no episode yet: holding, waiting for reset
    RUNNING = "running"        # an episode: observations at the control rate
    DONE = "done"              # the episode ended (is_last sent): holding, waiting for reset
    TORQUE_OFF = "torque_off"  # e-stop or torque_enable false: nothing is commanded
    FAULT = "fault"            # the serial link failed: nothing works until a restart


class SafetyServices:
    """estop, torque_enable, go_to_sleep; serial fault handling; diagnostics."""

    def on_go_to_sleep(self, request: Trigger.Request, response: Trigger.Response):
        refusal = self._refusal()
        if refusal:
            self.get_logger().error(f"go_to_sleep refused: {refusal}")
            response.success, response.message = False, refusal
            return response
        self._end_running_episode("going to the sleep pose")
        error = self.move_to(robot_config.pose(self.config, "sleep"), "the sleep pose")
        if error:
            self.get_logger().error(f"go_to_sleep failed: {error}; holding where the arm is")
        response.success, response.message = not error, error or "at the sleep pose"
        return response

    def on_estop(self, request: Trigger.Request, response: Trigger.Response):
        self.get_logger().error("E-STOP: torque off")
        response.success, response.message = self._torque_off("e-stop")
        return response

    def on_torque_enable(self, request: SetBool.Request, response: SetBool.Response):
        if not request.data:
            response.success, response.message = self._torque_off("torque_enable false")
            return response
        if self.phase is Phase.FAULT:
            response.success, response.message = False, self._refusal()
            return response
        with self._lock:
            ok, _ = self._io(self.backend.set_torque, True)
            if ok:
                self._stop_motion.clear()
                self.gate.start(time.monotonic(), self.last_reading.position)
                self.phase = Phase.IDLE if self.phase is Phase.TORQUE_OFF else self.phase
        response.success = ok
        response.message = "torque on, holding" if ok else \
            f"torque on failed: {self.fault_message}"
        return response

    def _torque_off(self, why: str) -> tuple[bool, str]:
        self._stop_motion.set()  # a reset or sleep motion stops at its next period
        try:
            self.backend.set_torque(False)
            ok, message = True, f"torque off ({why}); torque_enable true re-arms"
        except SerialFault as err:
            ok, message = False, f"torque off failed: {err}"
        self._end_running_episode(why)
        if self.phase is not Phase.FAULT:
            self.phase = Phase.TORQUE_OFF
        self.publish_diagnostics()
        return ok, message

    def _refusal(self) -> str:
        if self.phase is Phase.FAULT:
            return (f"the driver is in a fault state: {self.fault_message}; fix the link and "
                    "restart the driver")
        if self.phase is Phase.TORQUE_OFF:
            return "torque is off (e-stop): call torque_enable with data=true first"
        return ""

    # --- serial errors and diagnostics --------------------------------------------------------

    def _io(self, call, *args) -> tuple[bool, object]:
        """Run one backend call; a SerialFault is logged with its servo, counted, published as
        a diagnostic, and after a lost link or too many in a row puts the node in FAULT.
        Returns (True, the call's result) or (False, None) after a fault."""
        try:
            return True, call(*args)
        except SerialFault as err:
            self.counts["serial_errors"] += 1
            self._errors_in_a_row += 1
            where = self.backend.servo_name(err.servo_id) if err.servo_id is not None \
                else self.backend.port
            self.get_logger().error(f"serial error ({where}): {err}", throttle_duration_sec=1.0)
            self.fault_message = str(err)
            if err.link_lost or self._errors_in_a_row >= self.p["max_consecutive_errors"]:
                self._enter_fault(err)
            self.publish_diagnostics()
            return False, None

    def _enter_fault(self, err: SerialFault) -> None:
        if self.phase is Phase.FAULT:
            return
        self._end_running_episode(f"serial fault: {err}")
        self.phase = Phase.FAULT
        self._stop_motion.set()
        self.get_logger().error(
            f"FAULT on {self.backend.port}: {err}. Commands stopped; the arm holds its last "
            "target if it still has power. Check the USB cable, the adapter and the arm's power "
            "supply, then restart the driver.")
        try:  # a partly working bus still takes the hold
            self.backend.write(self.last_reading.position)
        except SerialFault:
            pass

    def _log_retry(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=1.0)

    def publish_diagnostics(self) -> None:
        level, message = {Phase.FAULT: ("error", self.fault_message),
                          Phase.TORQUE_OFF: ("warn", "torque off (e-stop)")}.get(
            self.phase, ("ok", self.phase.value))
        arm_level, arm_message = self.backend.health()
        if level == "ok" and arm_level != "ok":
            level, message = arm_level, arm_message
        elif level == "ok" and self._errors_in_a_row:
            level, message = "warn", f"serial errors: {self.fault_message}"
        elif level == "ok" and self.phase is Phase.RUNNING and self.gate.holding:
            message = "running, holding (no fresh action)"
        values = dict(self.backend.info(), phase=self.phase.value, **self._counters())
        self._publish(self.pub_diag, messages.diagnostic(
            f"{self.get_fully_qualified_name()}: {self.robot}", level, message,
            self.backend.port, values, self._now()))
