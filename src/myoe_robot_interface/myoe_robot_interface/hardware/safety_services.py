"""The e-stop, torque and sleep services of a hardware node, as calls of its episode machine
and reset sequence (`episode_phases`, `reset_sequence`: what each does, and what serial errors
and the fault do). A mixin of HardwareNode, which owns the machine (`episode`) and the
sequence (`resets`)."""

from __future__ import annotations

from std_srvs.srv import SetBool, Trigger


class SafetyServices:
    """estop, torque_enable, go_to_sleep, rearm; the backend's retries in the log."""

    def _make_safety_services(self, motion, urgent) -> None:
        """go_to_sleep in the motion callback group (with the ticks and reset); estop and
        torque_enable in the urgent one, so they answer during a motion."""
        self.srv_estop = self.create_service(Trigger, "estop", self.on_estop,
                                             callback_group=urgent)
        self.srv_torque = self.create_service(SetBool, "torque_enable", self.on_torque_enable,
                                              callback_group=urgent)
        self.srv_sleep = self.create_service(Trigger, "go_to_sleep", self.on_go_to_sleep,
                                             callback_group=motion)
        self.srv_rearm = self.create_service(Trigger, "rearm", self.on_rearm,
                                             callback_group=motion)

    def on_rearm(self, request: Trigger.Request, response: Trigger.Response):
        """Lost joints that answer again: re-armed now (lost_joints)."""
        response.success, response.message = self.episode.lost_joints.rearm("rearm service")
        return response

    def on_go_to_sleep(self, request: Trigger.Request, response: Trigger.Response):
        response.success, response.message = self.resets.go_to_sleep()
        return response

    def on_estop(self, request: Trigger.Request, response: Trigger.Response):
        response.success, response.message = self.episode.estop()
        return response

    def on_torque_enable(self, request: SetBool.Request, response: SetBool.Response):
        if request.data:
            response.success, response.message = self.episode.torque_enable()
        else:
            response.success, response.message = self.episode.torque_off("torque_enable false")
        return response

    def _log_retry(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=1.0)
