# 7Bot (V2 firmware): the robot description the sevenbot_driver reads (robot_config parameter).
# Runtime settings (rates, episode length, target, port, ...) are ROS parameters; see
# sevenbot_reach.yaml beside this file.
#
# joints: in servo order 0..6 (six joints, then the end effector). The servos take whole
#   degrees 0..180; joint radians map to them as deg = zero_deg + direction * degrees(rad)
#   (the arm's offsets: 90 deg is the middle of each servo). lower/upper in radians stay clear
#   of the mechanical stops; check them on your arm before the first run (docs/real_robot.md).
#   max_velocity (rad/s) is the safety layer's limit for actions and is also written to the
#   controller's speed registers (unit 1.9 deg/s), so the firmware enforces it a second time.
robot: 7bot
port: /dev/tty7bot         # the udev rule in udev/99-myoe-robots.rules makes this link
baud_rate: 115200

joints:
  - {name: base,        zero_deg: 90, direction: 1, lower: -1.40, upper: 1.40, max_velocity: 1.0}
  - {name: shoulder,    zero_deg: 90, direction: 1, lower: -1.20, upper: 1.20, max_velocity: 1.0}
  - {name: elbow,       zero_deg: 90, direction: 1, lower: -0.90, upper: 1.20, max_velocity: 1.0}
  - {name: wrist_roll,  zero_deg: 90, direction: 1, lower: -1.40, upper: 1.40, max_velocity: 1.5}
  - {name: wrist_pitch, zero_deg: 90, direction: 1, lower: -1.40, upper: 1.40, max_velocity: 1.5}
  - {name: wrist_yaw,   zero_deg: 90, direction: 1, lower: -1.40, upper: 1.40, max_velocity: 1.5}
  - {name: effector,    zero_deg: 90, direction: 1, lower: -1.00, upper: 1.00, max_velocity: 2.0}

poses:
  sleep: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]     # all servos at 90 deg
  reset: [0.0, 0.3, 0.3, 0.0, 0.0, 0.0, 0.0]     # each reach episode starts here
