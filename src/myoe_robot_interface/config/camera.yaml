# camera: an OpenCV VideoCapture as camera/<camera_name>/image_raw (sensor_msgs/Image, rgb8), for
# a robot whose driver has no camera of its own.
#   ./myoe run myoe_robot_interface camera --ros-args --params-file <this file> -p device:=/dev/video0
/**/camera:
  ros__parameters:
    device: "0"                 # VideoCapture device: index, /dev/videoN or a video file
    camera_name: front          # the name in the topic
    rate_hz: 10.0               # images per second
    height: 64                  # published image height
    width: 64                   # published image width
    capture_width: 0            # width asked of the camera (0: its default)
    capture_height: 0           # height asked of the camera (0: its default)
    fps: 30.0                   # capture rate asked of the camera
    loop: false                 # restart a video file at its end
