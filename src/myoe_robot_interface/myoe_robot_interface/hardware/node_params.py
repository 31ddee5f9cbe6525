"""The ROS parameters every hardware driver node shares: its episode machine's
(`episode_phases.EpisodeSettings`) and the node's own, as settings dataclasses."""

from __future__ import annotations

import dataclasses

from rclpy.node import Node

from myoe_robot_interface.hardware.episode_phases import EpisodeSettings
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.settings import setting


@dataclasses.dataclass(frozen=True)
class HardwareSettings:
    """What a hardware node reads besides its episode machine's settings (`episode`)."""

    episode: EpisodeSettings
    control_rate_hz: float = setting(10.0, "observations (and motor commands) per second",
                                     low=1e-3)
    watchdog_timeout_s: float = setting(0.5, "hold position when no action arrived for this "
                                        "long (longer than one control period)")
    speed_scale: float = setting(1.0, "fraction (0, 1] of the config's joint speed limits that "
                                 "actions may use", low=1e-6, high=1.0)
    reset_pose: tuple[float, ...] = setting((), "joint positions (rad) of the reset pose "
                                            "(empty: the config's 'reset' pose)", items=float)
    teach_action_topic: str = setting("demo_action", "teach: topic of the recovered actions "
                                      "(the recorder's action_topic)")
    emulate: bool = setting(False, "start an emulated arm on a pseudo-terminal in this process "
                            "and drive it instead of the hardware")
    robot_config: str = setting("", "robot YAML (joints, limits, poses); empty: the package's")
    camera_device: str = setting("", "OpenCV VideoCapture device (index, /dev/videoN or file); "
                                 "empty: no camera")
    camera_name: str = setting("front", "camera name in observations and topics")
    camera_fps: float = setting(30.0, "capture rate asked of the camera", low=1e-3)
    camera_loop: bool = setting(False, "restart a video file at its end")
    image_height: int = setting(64, "observation image height", low=1)
    image_width: int = setting(64, "observation image width", low=1)
    diagnostics_period_s: float = setting(1.0, "diagnostics period", low=1e-3)

    def __post_init__(self) -> None:
        if not self.watchdog_timeout_s > 1.0 / self.control_rate_hz:
            raise ValueError(f"watchdog_timeout_s ({self.watchdog_timeout_s}) must be longer "
                             f"than one control period ({1.0 / self.control_rate_hz:.3f} s), "
                             "or the arm would hold between two actions")


def declare_hardware_params(node: Node) -> HardwareSettings:
    """Declare the shared parameters and return their values; ValueError names a bad one."""
    return declare_settings(node, HardwareSettings,
                            episode=declare_settings(node, EpisodeSettings))
