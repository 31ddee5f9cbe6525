"""camera: an OpenCV VideoCapture as a ROS camera, publishing `camera/<name>/image_raw`
(sensor_msgs/Image, rgb8, upright) at a fixed rate. For a robot whose driver has no camera of
its own; a hardware driver can also open one itself (its camera_device parameter).

  ./myoe run myoe_robot_interface camera --ros-args -p device:=/dev/video0 -p rate_hz:=10.0
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from sensor_msgs.msg import Image

from myoe_robot_interface import conversions, params
from myoe_robot_interface.hardware.camera import Camera, CameraError
from myoe_robot_interface.run_node import run_node


class CameraNode(Node):
    """Publishes the camera's newest frame every 1 / rate_hz seconds."""

    def __init__(self, **kwargs) -> None:
        super().__init__("camera", **kwargs)
        device = params.declare(self, "device", "0", "VideoCapture device: index, /dev/videoN "
                                "or a video file")
        self.camera_name = params.declare(self, "camera_name", "front", "name in the topic")
        rate = params.declare(self, "rate_hz", 10.0, "images per second")
        height = params.declare(self, "height", 64, "published image height")
        width = params.declare(self, "width", 64, "published image width")
        capture_width = params.declare(self, "capture_width", 0, "width asked of the camera "
                                       "(0: its default)")
        capture_height = params.declare(self, "capture_height", 0, "height asked of the camera")
        fps = params.declare(self, "fps", 30.0, "capture rate asked of the camera")
        loop = params.declare(self, "loop", False, "restart a video file at its end")
        if not rate > 0:
            raise ValueError(f"rate_hz must be positive, got {rate}")

        self.camera = Camera(device, height, width, capture_width, capture_height, fps, loop)
        self.pub_image = self.create_publisher(Image, f"camera/{self.camera_name}/image_raw", 10)
        self.tmr_publish = self.create_timer(1.0 / rate, self.publish)
        self.get_logger().info(f"camera {device!r} as camera/{self.camera_name}/image_raw, "
                               f"{width}x{height} at {rate:g} Hz")

    def publish(self) -> None:
        try:
            image = self.camera.latest()
        except CameraError as err:
            self.get_logger().warn(str(err), throttle_duration_sec=2.0)
            return
        msg = conversions.array_to_image(image)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.camera_name
        self.pub_image.publish(msg)

    def destroy_node(self) -> None:
        self.camera.close()
        super().destroy_node()


def main(args=None) -> int:
    # no camera, or bad parameters
    return run_node(CameraNode, name="camera", errors=(CameraError, ValueError), args=args)


if __name__ == "__main__":
    sys.exit(main())
