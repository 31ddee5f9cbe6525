"""The ROS parameters every hardware driver node shares, declared with descriptors and checked."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from myoe_robot_interface import params

MODES = ("control", "teach")
SHUTDOWN_MODES = ("hold", "sleep", "torque_off")


def _declare(node: Node, name: str, default: Any, description: str, read_only: bool = True,
             array_type: Parameter.Type | None = None) -> Any:
    if array_type is not None:  # an empty list default needs its type spelled out
        descriptor = ParameterDescriptor(description=description, read_only=read_only)
        return list(node.declare_parameter(name, array_type, descriptor).value or [])
    return params.declare(node, name, default, description, read_only)


def declare_hardware_params(node: Node) -> dict[str, Any]:
    """Declare the shared parameters and return their values; ValueError names a bad one."""
    d = _declare
    p = {
        "control_rate_hz": d(node, "control_rate_hz", 10.0, "observations (and motor commands) "
                             "per second"),
        "max_episode_steps": d(node, "max_episode_steps", 100, "actions per episode; the "
                               "observation at this step has is_last"),
        "end_on_success": d(node, "end_on_success", True, "end the episode (is_terminal) at the "
                            "first success"),
        "watchdog_timeout_s": d(node, "watchdog_timeout_s", 0.5, "hold position when no action "
                                "arrived for this long"),
        "speed_scale": d(node, "speed_scale", 1.0, "fraction (0, 1] of the config's joint speed "
                         "limits that actions may use"),
        "reset_pose": d(node, "reset_pose", None, "joint positions (rad) of the reset pose "
                        "(empty: the config's 'reset' pose)",
                        array_type=Parameter.Type.DOUBLE_ARRAY),
        "reset_speed_rad_s": d(node, "reset_speed_rad_s", 0.5, "joint speed of reset and sleep "
                               "motions"),
        "reset_tolerance_rad": d(node, "reset_tolerance_rad", 0.05, "a pose is reached when every "
                                 "joint is this close"),
        "reset_timeout_s": d(node, "reset_timeout_s", 20.0, "give up a reset motion after this"),
        "mode": d(node, "mode", "control", "control (actions drive the arm) or teach (torque "
                  "off, a person moves the arm, recovered actions are published)"),
        "teach_lookahead_steps": d(node, "teach_lookahead_steps", 1, "teach: the action of step "
                                   "t is the position observed at t + this"),
        "teach_action_topic": d(node, "teach_action_topic", "demo_action", "teach: topic of the "
                                "recovered actions (the recorder's action_topic)"),
        "shutdown_mode": d(node, "shutdown_mode", "hold", "on shutdown: hold (torque stays on), "
                           "sleep (go to the sleep pose, then torque off) or torque_off"),
        "reboot_on_reset": d(node, "reboot_on_reset", False, "a reset first reboots the servos "
                             "that report a hardware error (overload, overheating, voltage); "
                             "false: it is refused until reboot_servo was called"),
        "max_consecutive_errors": d(node, "max_consecutive_errors", 5, "serial errors in a row "
                                    "(each after its retries) before the driver faults"),
        "emulate": d(node, "emulate", False, "start an emulated arm on a pseudo-terminal in this "
                     "process and drive it instead of the hardware"),
        "robot_config": d(node, "robot_config", "", "robot YAML (joints, limits, poses); empty: "
                          "the package's"),
        "camera_device": d(node, "camera_device", "", "OpenCV VideoCapture device (index, "
                           "/dev/videoN or file); empty: no camera"),
        "camera_name": d(node, "camera_name", "front", "camera name in observations and topics"),
        "camera_fps": d(node, "camera_fps", 30.0, "capture rate asked of the camera"),
        "camera_loop": d(node, "camera_loop", False, "restart a video file at its end"),
        "image_height": d(node, "image_height", 64, "observation image height"),
        "image_width": d(node, "image_width", 64, "observation image width"),
        "diagnostics_period_s": d(node, "diagnostics_period_s", 1.0, "diagnostics period"),
    }
    _check(p)
    return p


def _check(p: dict[str, Any]) -> None:
    if not p["control_rate_hz"] > 0:
        raise ValueError(f"control_rate_hz must be positive, got {p['control_rate_hz']}")
    if p["max_episode_steps"] < 1:
        raise ValueError(f"max_episode_steps must be at least 1, got {p['max_episode_steps']}")
    if not p["watchdog_timeout_s"] > 1.0 / p["control_rate_hz"]:
        raise ValueError(f"watchdog_timeout_s ({p['watchdog_timeout_s']}) must be longer than "
                         f"one control period ({1.0 / p['control_rate_hz']:.3f} s), or the arm "
                         "would hold between two actions")
    if p["mode"] not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {p['mode']!r}")
    if p["shutdown_mode"] not in SHUTDOWN_MODES:
        raise ValueError(f"shutdown_mode must be one of {SHUTDOWN_MODES}, "
                         f"got {p['shutdown_mode']!r}")
    if p["teach_lookahead_steps"] < 1:
        raise ValueError("teach_lookahead_steps must be at least 1")
    for key in ("reset_speed_rad_s", "reset_tolerance_rad", "reset_timeout_s",
                "diagnostics_period_s"):
        if not p[key] > 0:
            raise ValueError(f"{key} must be positive, got {p[key]}")
    if p["max_consecutive_errors"] < 1:
        raise ValueError("max_consecutive_errors must be at least 1")
