"""What a hardware node publishes for its episode machine (`episode_phases.Outputs`): joint
states, observations with the camera's image, the recovered actions of teach mode, and the
diagnostics. A mixin of HardwareNode, which owns the publishers, the camera and the machine."""

from __future__ import annotations

import numpy as np
from myoe_msgs.msg import Observation

from myoe_robot_interface import conversions
from myoe_robot_interface.hardware import messages
from myoe_robot_interface.hardware.backend import JointReading


class NodeOutputs:
    """publish_joint_state, publish_observation, publish_demo_action, publish_diagnostics."""

    def publish_joint_state(self, reading: JointReading) -> None:
        self._publish(self.pub_joints, messages.joint_state(self.limits.names, reading,
                                                             self._now()))

    def publish_observation(self, obs: dict, episode_id: int, step: int) -> Observation:
        images = {}
        if self.camera is not None:
            images[self.p.camera_name] = self._camera_image()
        msg = conversions.make_observation(dict(obs, images=images), episode_id=episode_id,
                                           step=step, stamp=self._now(), frame_id=self.robot)
        self._publish(self.pub_obs, msg)
        if self.pub_image is not None and msg.images:
            self._publish(self.pub_image, msg.images[0])
        return msg

    def publish_demo_action(self, target: np.ndarray, episode_id: int, step: int) -> None:
        self._publish(self.pub_action, conversions.make_action(
            target, episode_id=episode_id, step=step, stamp=self._now()))

    def publish_diagnostics(self) -> None:
        level, message = self.episode.health()
        self._publish(self.pub_diag, messages.diagnostic(
            f"{self.get_fully_qualified_name()}: {self.robot}", level, message,
            self.backend.port, self.episode.diagnostic_values(), self._now()))

    def _now(self):
        return self.get_clock().now().to_msg()

    def _publish(self, publisher, msg) -> None:
        """Publish unless the context is already shut down (a clean stop after Ctrl-C still
        moves the arm, but nobody can hear about it)."""
        if self.context.ok():
            publisher.publish(msg)

    def _open_camera(self):
        if not self.p.camera_device:
            return None
        from myoe_robot_interface.hardware.camera import Camera

        return Camera(self.p.camera_device, self.p.image_height, self.p.image_width,
                      fps=self.p.camera_fps, loop=self.p.camera_loop)

    def _camera_image(self) -> np.ndarray:
        from myoe_robot_interface.hardware.camera import CameraError

        try:
            return self.camera.latest(timeout=1.0)
        except CameraError as err:
            self.get_logger().error(f"{err}; sending a black image", throttle_duration_sec=2.0)
            return np.zeros((self.p.image_height, self.p.image_width, 3), np.uint8)
