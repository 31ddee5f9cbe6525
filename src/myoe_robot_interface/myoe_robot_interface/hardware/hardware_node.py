"""The robot-interface node both hardware drivers subclass: a fixed-rate control loop around a
`RobotBackend` (the arm) and a `HardwareTask` (state, goal, success, reward).

Interfaces (relative names, so a namespace can hold several robots), as the sim bridge's:
  pub  observation (myoe_msgs/Observation)   sub  action (myoe_msgs/Action)
  pub  joint_states (sensor_msgs/JointState)  srv  reset (myoe_msgs/Reset), get_spec (GetSpec)
  pub  camera/<name>/image_raw (rgb8)         pub  /diagnostics (diagnostic_msgs/DiagnosticArray)
  srv  estop (std_srvs/Trigger)               srv  torque_enable (std_srvs/SetBool)
  srv  go_to_sleep (std_srvs/Trigger)         pub  demo_action (myoe_msgs/Action, teach mode)
  srv  stats (myoe_msgs/Stats)                srv  rearm (std_srvs/Trigger: lost servos back)

The node keeps ROS (parameters, publishers, services, timers, message conversion); what
happens in an episode is `episode_phases.EpisodeMachine` (phases, the control tick, actions,
teach mode, e-stop and torque, serial errors and the fault; its docstring says how each
behaves), and the motions between episodes (reset, sleep, the clean stop on shutdown) are
`reset_sequence.ResetSequence`; both run without ROS.
"""

from __future__ import annotations

import contextlib
import signal
import threading

from diagnostic_msgs.msg import DiagnosticArray
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from myoe_robot_interface import conversions, qos
from myoe_robot_interface.hardware import robot_config
from myoe_robot_interface.hardware.backend import HardwareTask, RobotBackend
from myoe_robot_interface.hardware.episode_phases import EpisodeMachine, Phase
from myoe_robot_interface.hardware.node_outputs import NodeOutputs
from myoe_robot_interface.hardware.node_params import declare_hardware_params
from myoe_robot_interface.hardware.reset_sequence import ResetSequence
from myoe_robot_interface.hardware.safety import ActionGate, SafetyLimiter
from myoe_robot_interface.hardware.safety_services import SafetyServices

__all__ = ["HardwareNode", "Phase"]  # Phase: where the drivers' tests import it from


class HardwareNode(SafetyServices, NodeOutputs, Node):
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
            self.p.robot_config or robot_config.default_config_path(
                self.config_package, self.config_file))
        self.limits = self.config["limits"]
        self.period = 1.0 / self.p.control_rate_hz
        self.reset_pose = robot_config.pose_or_override(self.config, "reset",
                                                        self.p.reset_pose)
        self.emulator = None
        self.backend: RobotBackend = self.open_backend()
        self.backend.on_retry = self._log_retry
        self.task: HardwareTask = self.make_task()
        self.gate = ActionGate(SafetyLimiter(self.limits, self.period, self.p.speed_scale),
                               self.p.watchdog_timeout_s)
        self.camera = self._open_camera()
        self.spec = robot_config.make_spec(self.robot, self.task, self.limits, self.p,
                                           "" if self.camera is None else self.p.camera_name)
        self.episode = EpisodeMachine(self.backend, self.task, self.gate,
                                      self.p.episode, self,
                                      self.get_logger())
        self.counts = self.episode.counts
        self.resets = ResetSequence(self.episode, self.reset_pose,
                                    lambda: robot_config.pose(self.config, "sleep"))
        self._make_interfaces()
        self.get_logger().info(
            f"{self.robot} on {self.backend.port}: {self.limits.size} joints "
            f"{list(self.limits.names)}, {self.p.control_rate_hz:g} Hz, "
            f"{self.p.episode.max_episode_steps} steps per episode, mode {self.p.episode.mode}"
            + (" (emulated arm)" if self.emulator else ""))

    def _make_interfaces(self) -> None:
        """Publishers, subscription, services and timers. Motion (ticks, reset, sleep) is one
        mutually exclusive group; e-stop and torque have their own, so they answer during a
        reset motion; the rest is reentrant."""
        control, urgent, io = (MutuallyExclusiveCallbackGroup(), MutuallyExclusiveCallbackGroup(),
                               ReentrantCallbackGroup())
        self.pub_obs = self.create_publisher(Observation, "observation", qos.STEPS)
        self.pub_action = self.create_publisher(Action, self.p.teach_action_topic, qos.STEPS)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_image = (self.create_publisher(
            Image, f"camera/{self.p.camera_name}/image_raw", 10) if self.camera else None)
        self.sub_action = self.create_subscription(Action, "action", self.on_action, qos.STEPS,
                                                   callback_group=io)
        self.srv_reset = self.create_service(Reset, "reset", self.on_reset, callback_group=control)
        self.srv_spec = self.create_service(GetSpec, "get_spec", self.on_get_spec,
                                            callback_group=io)
        self._make_safety_services(control, urgent)
        self.srv_stats = self.create_service(Stats, "stats", self.on_stats, callback_group=io)
        self.tmr_control = self.create_timer(self.period, self.episode.on_control_tick,
                                             callback_group=control)
        self.tmr_diag = self.create_timer(self.p.diagnostics_period_s, self.publish_diagnostics,
                                          callback_group=io)

    # --- what a driver provides --------------------------------------------------------------

    def declare_robot_parameters(self) -> None:
        """Declare the driver's own parameters (port, baud rate, ...)."""

    def open_backend(self) -> RobotBackend:
        raise NotImplementedError

    def make_task(self) -> HardwareTask:
        raise NotImplementedError

    # --- calls of the episode machine and its reset sequence --------------------------------

    def on_action(self, msg: Action) -> None:
        self.episode.on_action(msg.episode_id, msg.step,
                               lambda: conversions.action_to_array(msg, self.limits.size))

    def on_get_spec(self, request: GetSpec.Request, response: GetSpec.Response):
        response.spec = conversions.spec_to_msg(self.spec)
        return response

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        values = self.episode.counters()
        response.keys, response.values = list(values), [float(v) for v in values.values()]
        return response

    def on_reset(self, request: Reset.Request, response: Reset.Response):
        answer = self.resets.reset(request.seed)
        if answer.success:
            response.observation = answer.observation
            self.tmr_control.reset()
        response.success, response.message = answer.success, answer.message
        return response

    phase = property(lambda self: self.episode.phase, doc="the episode machine's Phase")
    fault_message = property(lambda self: self.episode.fault_message)

    def destroy_node(self) -> None:
        """Clean stop (`ResetSequence.shutdown`: end the episode, then what shutdown_mode
        says); close the port, the camera and the emulator."""
        if getattr(self, "resets", None) is not None:
            with _repeated_interrupts_said(self.get_logger()):  # a 2nd Ctrl-C would cut it
                self.resets.shutdown()
        if getattr(self, "backend", None) is not None:
            self.backend.close()
        if self.camera is not None:
            self.camera.close()
        if self.emulator is not None:
            self.emulator.close()
        super().destroy_node()


@contextlib.contextmanager
def _repeated_interrupts_said(log):
    """SIGINT while the clean stop moves the arm is said, not obeyed (in the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda *_: log.warn(
        "the clean stop is under way (the arm moves to its shutdown pose, then torque off, "
        "within reset_timeout_s); SIGKILL ends the driver at once, leaving the arm as it is"))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
