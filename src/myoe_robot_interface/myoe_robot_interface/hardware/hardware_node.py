"""The robot-interface node both hardware drivers subclass: a fixed-rate control loop around a
`RobotBackend` (the arm) and a `HardwareTask` (state, goal, success, reward).

Interfaces (relative names, so a namespace can hold several robots), as the sim bridge's:
  pub  observation (myoe_msgs/Observation)   sub  action (myoe_msgs/Action)
  pub  joint_states (sensor_msgs/JointState)  srv  reset (myoe_msgs/Reset), get_spec (GetSpec)
  pub  camera/<name>/image_raw (rgb8)         pub  /diagnostics (diagnostic_msgs/DiagnosticArray)
  srv  estop (std_srvs/Trigger)               srv  torque_enable (std_srvs/SetBool)
  srv  go_to_sleep (std_srvs/Trigger)         pub  demo_action (myoe_msgs/Action, teach mode)
  srv  stats (myoe_msgs/Stats)

Every tick: read the joints; apply the newest action of this episode through the safety layer
(clamp to the limits and the step limit; hold once the watchdog expires); publish the
observation with the step advanced by one. Actions are absolute joint position targets in
radians. The episode ends (is_last) at max_episode_steps, or on success (is_terminal).

Failures are events, logged with the joints concerned: a refused or failed reset or sleep
motion (the arm then holds the position measured when it gave up, never an older target); a
servo's hardware error (the episode ends as a failure, the other joints hold, and the next
reset is refused until the servo is recovered, or recovers it with reboot_on_reset:=true); a
sleep pose not reached on shutdown (torque stays on, the arm holds).

Teach mode (mode:=teach): torque off, a person moves the arm; the node publishes each
observation and, on `demo_action` (parameter teach_action_topic), the recovered action of an
earlier step: the joint position observed `teach_lookahead_steps` ticks later, as the position
target (1: the next observation). Actions on `action` are ignored while teaching.
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_srvs.srv import SetBool, Trigger

from myoe_robot_interface import conversions, qos
from myoe_robot_interface.hardware import messages, motion, robot_config
from myoe_robot_interface.hardware.backend import HardwareTask, JointReading, RobotBackend
from myoe_robot_interface.hardware.motion import RecoveredActions
from myoe_robot_interface.hardware.node_params import declare_hardware_params
from myoe_robot_interface.hardware.safety import ActionGate, SafetyLimiter, UnsafeActionError
from myoe_robot_interface.hardware.safety_services import Phase, SafetyServices


class HardwareNode(SafetyServices, Node):
    """Subclasses set `robot`, `config_package`, `config_file` and implement `open_backend` and
    `make_task` (and may add parameters in `declare_robot_parameters`)."""

    robot = "hardware"
    config_package = ""
    config_file = ""

    def __init__(self, node_name: str, **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.p = declare_hardware_params(self)
        self.declare_robot_parameters()
        self.config = robot_config.load_robot_config(
            self.p["robot_config"] or robot_config.default_config_path(
                self.config_package, self.config_file))
        self.limits = self.config["limits"]
        self.period = 1.0 / self.p["control_rate_hz"]
        self.reset_pose = robot_config.pose_or_override(self.config, "reset",
                                                        self.p["reset_pose"])
        self.emulator = None
        self.backend: RobotBackend = self.open_backend()
        self.backend.on_retry = self._log_retry
        self.task: HardwareTask = self.make_task()
        self.teach = self.p["mode"] == "teach"
        self.gate = ActionGate(SafetyLimiter(self.limits, self.period, self.p["speed_scale"]),
                               self.p["watchdog_timeout_s"])
        self.camera = self._open_camera()
        self.spec = robot_config.make_spec(self.robot, self.task, self.limits, self.p,
                                           "" if self.camera is None else self.p["camera_name"])

        self.phase = Phase.IDLE
        self.fault_message = ""
        self.episode_id = time.time_ns() // 1_000_000  # ms since the epoch: unique per run
        self.step = 0
        self.counts = collections.Counter({k: 0 for k in (
            "steps", "episodes", "rejected_actions", "stale_actions", "late_actions",
            "serial_errors")})
        self._errors_in_a_row = 0
        self._servo_faults: dict[int, str] = {}
        self._rng = np.random.default_rng()
        self._lock = threading.RLock()  # episode state: ticks vs e-stop vs reset
        self._stop_motion = threading.Event()
        self.recovered = RecoveredActions(self.gate.limiter, self.p["teach_lookahead_steps"])
        self.last_reading: JointReading = self.backend.read()
        self.gate.start(time.monotonic(), self.last_reading.position)
        self._make_interfaces()
        if self.teach:
            self.backend.set_torque(False)
        self.get_logger().info(
            f"{self.robot} on {self.backend.port}: {self.limits.size} joints "
            f"{list(self.limits.names)}, {self.p['control_rate_hz']:g} Hz, "
            f"{self.p['max_episode_steps']} steps per episode, mode {self.p['mode']}"
            + (" (emulated arm)" if self.emulator else ""))

    def _make_interfaces(self) -> None:
        """Publishers, subscription, services and timers. Motion (ticks, reset, sleep) is one
        mutually exclusive group; e-stop and torque have their own, so they answer during a
        reset motion; the rest is reentrant."""
        control, urgent, io = (MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup(),
                               ReentrantCallbackGroup())
        self.pub_obs = self.create_publisher(Observation, "observation", qos.STEPS)
        self.pub_action = self.create_publisher(Action, self.p["teach_action_topic"], qos.STEPS)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_image = (self.create_publisher(
            Image, f"camera/{self.p['camera_name']}/image_raw", 10) if self.camera else None)
        self.sub_action = self.create_subscription(Action, "action", self.on_action, qos.STEPS,
                                                   callback_group=io)
        self.srv_reset = self.create_service(Reset, "reset", self.on_reset, callback_group=control)
        self.srv_spec = self.create_service(GetSpec, "get_spec", self.on_get_spec,
                                            callback_group=io)
        self.srv_estop = self.create_service(Trigger, "estop", self.on_estop,
                                             callback_group=urgent)
        self.srv_torque = self.create_service(SetBool, "torque_enable", self.on_torque_enable,
                                              callback_group=urgent)
        self.srv_sleep = self.create_service(Trigger, "go_to_sleep", self.on_go_to_sleep,
                                             callback_group=control)
        self.srv_stats = self.create_service(Stats, "stats", self.on_stats, callback_group=io)
        self.tmr_control = self.create_timer(self.period, self.on_tick, callback_group=control)
        self.tmr_diag = self.create_timer(self.p["diagnostics_period_s"], self.publish_diagnostics,
                                          callback_group=io)

    # --- what a driver provides --------------------------------------------------------------

    def declare_robot_parameters(self) -> None:
        """Declare the driver's own parameters (port, baud rate, ...)."""

    def open_backend(self) -> RobotBackend:
        raise NotImplementedError

    def make_task(self) -> HardwareTask:
        raise NotImplementedError

    # --- the control loop --------------------------------------------------------------------

    def on_tick(self) -> None:
        if self.phase is Phase.FAULT:
            return
        with self._lock:
            ok, reading = self._io(self.backend.read)
            if not ok:
                return
            self.last_reading = reading
            self._publish(self.pub_joints, messages.joint_state(self.limits.names, reading,
                                                                 self._now()))
            if self.phase in (Phase.TORQUE_OFF, Phase.FAULT):
                return
            faults = self.backend.servo_faults()
            if faults != self._servo_faults:
                self._on_servo_faults(faults)
            if not self.teach:
                target = self.gate.command(reading.position, time.monotonic())
                if not self._io(self.backend.write, target)[0]:
                    return
            self._errors_in_a_row = 0
            if self.phase is Phase.RUNNING:
                self._advance(reading)

    def _advance(self, reading: JointReading) -> None:
        """One step of the running episode: the observation (and, teaching, the recovered
        actions it completes)."""
        self.step += 1
        success = bool(self.task.success(reading))
        terminal = success and self.p["end_on_success"]
        last = terminal or self.step >= self.p["max_episode_steps"]
        if self.teach:
            self._publish_recovered_actions(reading, last)
        self._publish_observation(reading, success=success, last=last, terminal=terminal)
        if last:
            self._finish()

    def _publish_observation(self, reading: JointReading, *, success: bool = False,
                             last: bool = False, terminal: bool = False,
                             first: bool = False) -> Observation:
        images = {}
        if self.camera is not None:
            images[self.p["camera_name"]] = self._camera_image()
        obs = {"state": self.task.state(reading), "goal": self.task.goal(), "images": images,
               "reward": 0.0 if first else self.task.reward(reading, success),
               "success": success, "is_first": first, "is_last": last, "is_terminal": terminal}
        msg = conversions.make_observation(obs, episode_id=self.episode_id, step=self.step,
                                           stamp=self._now(), frame_id=self.robot)
        self._publish(self.pub_obs, msg)
        if self.pub_image is not None and msg.images:
            self._publish(self.pub_image, msg.images[0])
        self.counts["steps"] += 0 if first else 1
        return msg

    def _publish_recovered_actions(self, reading: JointReading, last: bool) -> None:
        for step, target in self.recovered.observe(self.step, reading.position, last):
            self._publish(self.pub_action, conversions.make_action(
                target, episode_id=self.episode_id, step=step, stamp=self._now()))

    def _on_servo_faults(self, faults: dict[int, str]) -> None:
        """A servo reported a hardware error (its torque is off): log the joint and the cause,
        end a running episode as a failure, hold the other joints where they are."""
        for servo_id, what in faults.items():
            if self._servo_faults.get(servo_id) != what:
                self.get_logger().error(
                    f"hardware error on {what}: its torque is off; the other joints hold "
                    f"where they are; the next reset needs reboot_servo (servo_id {servo_id})"
                    + (", which it does itself (reboot_on_reset)" if self.p["reboot_on_reset"]
                       else ""))
        for servo_id in set(self._servo_faults) - set(faults):
            self.get_logger().info(f"hardware error cleared: {self._servo_faults[servo_id]}")
        self._servo_faults = dict(faults)
        if faults:
            self._end_running_episode("hardware error: " + "; ".join(faults.values()),
                                      failed=True)
            self.gate.start(time.monotonic(), self.last_reading.position)
        self.publish_diagnostics()

    def _finish(self) -> None:
        self.phase = Phase.DONE
        self.counts["episodes"] += 1
        self.gate.start(time.monotonic(), self.last_reading.position)

    def _end_running_episode(self, why: str, failed: bool = False) -> None:
        """Close a running episode with one more observation marked is_last (truncated; not a
        success when `failed`)."""
        with self._lock:
            if self.phase is not Phase.RUNNING:
                return
            self.step += 1
            if self.teach:
                self._publish_recovered_actions(self.last_reading, True)
            success = not failed and bool(self.task.success(self.last_reading))
            self._publish_observation(self.last_reading, success=success, last=True)
            self._finish()
            self.get_logger().info(f"episode {self.episode_id} ended at step {self.step}: {why}")

    # --- actions -----------------------------------------------------------------------------

    def on_action(self, msg: Action) -> None:
        if self.teach:
            return  # our own recovered actions, or someone else's: the person drives
        if self.phase is not Phase.RUNNING or msg.episode_id != self.episode_id:
            self.counts["stale_actions"] += 1  # no episode, or another one's
            return
        try:
            values = conversions.action_to_array(msg, self.limits.size)
            self.gate.accept(values, time.monotonic())
            self.counts["late_actions"] += int(msg.step < self.step)  # applied all the same
        except (conversions.ConversionError, UnsafeActionError) as err:
            self.counts["rejected_actions"] += 1
            self.get_logger().error(f"action for step {msg.step} rejected, not applied: {err}",
                                    throttle_duration_sec=1.0)

    # --- services ----------------------------------------------------------------------------

    def on_get_spec(self, request: GetSpec.Request, response: GetSpec.Response):
        response.spec = conversions.spec_to_msg(self.spec)
        return response

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        values = self._counters()
        response.keys, response.values = list(values), [float(v) for v in values.values()]
        return response

    def _counters(self) -> dict[str, int]:
        values = {"episode_id": self.episode_id, "episode_step": self.step}
        for extra in (self.counts, self.gate.counts, self.backend.stats):
            values.update(extra)
        return values

    def on_reset(self, request: Reset.Request, response: Reset.Response):
        refusal = self._refusal() or self._recover_servos()
        if refusal:
            self.get_logger().error(f"reset refused: {refusal}")
            response.success, response.message = False, refusal
            return response
        self._end_running_episode("reset requested")
        if request.seed >= 0:
            self._rng = np.random.default_rng(request.seed)
        error = self.move_to(self.reset_pose, "the reset pose")
        if error:
            self.get_logger().error(f"reset failed: {error}; holding where the arm is")
            response.success, response.message = False, error
            return response
        with self._lock:
            if self.teach:
                self._io(self.backend.set_torque, False)
            self.task.reset(self._rng)
            self.episode_id += 1
            self.step = 0
            self.recovered.start()
            self.gate.start(time.monotonic(), self.last_reading.position)
            self.phase = Phase.RUNNING
            response.observation = self._publish_observation(self.last_reading, first=True)
            self.tmr_control.reset()
        response.success, response.message = True, f"episode {self.episode_id} started"
        return response

    def _recover_servos(self) -> str:
        """'' when no servo reports a hardware error (after rebooting them, with
        reboot_on_reset), else why a reset must wait."""
        faults = self.backend.servo_faults()
        if faults and self.p["reboot_on_reset"]:
            for servo_id, what in faults.items():
                self.get_logger().warn(f"reset: rebooting {what} (reboot_on_reset)")
                try:
                    ok = self._io(self.backend.recover, servo_id)[0]
                except (NotImplementedError, ValueError) as err:
                    return f"{what}; it cannot be recovered: {err}"
                if not ok:
                    return f"rebooting {what} failed: {self.fault_message}"
            with self._lock:
                ok, reading = self._io(self.backend.read)
            if ok:
                self.last_reading = reading
            faults = self.backend.servo_faults()
        if not faults:
            return ""
        return ("hardware error on " + "; ".join(faults.values()) + ": its torque is off; call "
                + ", ".join(f"reboot_servo (servo_id {i})" for i in faults)
                + " first, or set reboot_on_reset:=true")

    # --- motion at safe speed ----------------------------------------------------------------

    def move_to(self, pose: np.ndarray, what: str) -> str:
        """Move to `pose` at reset_speed_rad_s; '' when there, else why not. Blocks; the
        control timer shares this callback group, so no tick interleaves."""
        if self.teach and not self._io(self.backend.set_torque, True)[0]:
            return f"moving to {what} failed: {self.fault_message}"

        def seen(reading: JointReading) -> None:
            self.last_reading = reading
            self._publish(self.pub_joints, messages.joint_state(self.limits.names, reading,
                                                                self._now()))

        ok, error = self._io(lambda: motion.move_to(
            self.backend, self.gate.limiter, pose, speed=self.p["reset_speed_rad_s"],
            tolerance=self.p["reset_tolerance_rad"], timeout=self.p["reset_timeout_s"],
            stop=self._stop_motion, lock=self._lock, on_reading=seen))
        if not ok or error:  # hold what was measured last, never the target before the motion
            self.gate.start(time.monotonic(), self.last_reading.position)
            return f"moving to {what} failed: {self.fault_message}" if not ok \
                else f"moving to {what}: {error}"
        self.gate.start(time.monotonic(), pose)
        return ""

    # --- shutdown ----------------------------------------------------------------------------

    def destroy_node(self) -> None:
        """Clean stop: end the episode, hold, then what shutdown_mode says; close the port. A
        sleep pose not reached leaves the torque on, holding where the arm is: off anywhere
        else the PX100 falls (only torque_off, estop or torque_enable false turn it off)."""
        if getattr(self, "backend", None) is not None:
            self._end_running_episode("shutdown")
            mode = self.p["shutdown_mode"]
            if self.phase not in (Phase.FAULT, Phase.TORQUE_OFF) and not self.teach:
                error = ""
                if mode == "sleep":
                    error = self.move_to(robot_config.pose(self.config, "sleep"), "the sleep pose")
                if error:
                    self.get_logger().error(f"shutdown: {error}; torque stays ON: the arm holds "
                                            "where it is (shutdown_mode torque_off turns it off)")
                elif mode in ("sleep", "torque_off"):
                    self._io(self.backend.set_torque, False)
            self.backend.close()
        if self.camera is not None:
            self.camera.close()
        if self.emulator is not None:
            self.emulator.close()
        super().destroy_node()

    # --- helpers -----------------------------------------------------------------------------

    def _now(self):
        return self.get_clock().now().to_msg()

    def _publish(self, publisher, msg) -> None:
        """Publish unless the context is already shut down (a clean stop after Ctrl-C still
        moves the arm, but nobody can hear about it)."""
        if self.context.ok():
            publisher.publish(msg)

    def _open_camera(self):
        if not self.p["camera_device"]:
            return None
        from myoe_robot_interface.hardware.camera import Camera

        return Camera(self.p["camera_device"], self.p["image_height"], self.p["image_width"],
                      fps=self.p["camera_fps"], loop=self.p["camera_loop"])

    def _camera_image(self) -> np.ndarray:
        from myoe_robot_interface.hardware.camera import CameraError

        try:
            return self.camera.latest(timeout=1.0)
        except CameraError as err:
            self.get_logger().error(f"{err}; sending a black image", throttle_duration_sec=2.0)
            return np.zeros((self.p["image_height"], self.p["image_width"], 3), np.uint8)
