# Trossen PincherX-100: the robot description the px100_driver reads (robot_config parameter).
# Runtime settings (rates, episode length, port, ...) are ROS parameters; see
# px100_block_picking.yaml beside this file.
#
# joints: in bus order; id = the servo's Dynamixel ID; lower/upper in radians (0 rad = servo
#   tick 2048, the arm's "home" pose); max_velocity in rad/s is the safety layer's speed limit
#   for actions (an action moves a joint at most max_velocity / control_rate_hz per tick).
#   Limits follow Trossen's PX100 specification (waist +-180 deg, shoulder -111/+107, elbow
#   -121/+92, wrist angle -100/+123 deg), a little inside. The gripper range is the servo's
#   angle between open and closed fingers: measure yours (first-run checklist, docs/real_robot.md).
robot: px100
port: /dev/ttyDXL          # the udev rule in udev/99-myoe-robots.rules makes this link
baud_rate: 1000000

joints:
  - {name: waist,       id: 1, lower: -3.05, upper: 3.05, max_velocity: 1.5}
  - {name: shoulder,    id: 2, lower: -1.90, upper: 1.82, max_velocity: 1.5}
  - {name: elbow,       id: 3, lower: -2.06, upper: 1.55, max_velocity: 1.5}
  - {name: wrist_angle, id: 4, lower: -1.70, upper: 2.10, max_velocity: 2.0}
  - {name: gripper,     id: 5, lower: -0.70, upper: 0.70, max_velocity: 3.0}

# The servos' own motion profile for position-mode joints (written at start-up).
profile:
  velocity_rad_s: 2.0        # Profile Velocity (112), capped by each joint's max_velocity
  acceleration_rad_s2: 10.0  # Profile Acceleration (108)

gripper:
  joint: gripper
  mode: pwm                  # pwm (squeezes with at most pwm_limit) or position
  pwm_limit: 350             # of 885 (100 % duty): the grip strength
  pwm_per_rad: 600.0         # PWM per radian of position error (a P controller)

poses:
  sleep: [0.0, -1.88, 1.50, 0.80, 0.0]  # folded on its rest; torque can go off here
  home: [0.0, 0.0, 0.0, 0.0, 0.0]
  reset: [0.0, -0.40, 0.60, 0.70, 0.0]  # each episode's start: above the table
