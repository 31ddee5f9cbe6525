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

# The gripper squeezes a block with at most pwm_limit in either mode.
#   position: the servo's own position loop (1 kHz inside the servo) with its PWM Limit (36)
#     set to pwm_limit: it settles at any control rate. The shipped mode.
#   pwm: the driver's P controller sets Goal PWM once per control tick; its gain is
#     pwm_per_rad, but at most what closes pwm_settle_fraction of the error in one control
#     period at the servo's no-load speed, so a PWM held for a whole period (1 s at the
#     paper's 1 Hz) cannot overshoot; Goal PWM is 0 within pwm_deadband_rad of the target.
# pwm_limit is also capped at the PWM that moves the gripper at its max_velocity unloaded.
gripper:
  joint: gripper
  mode: position             # position or pwm
  pwm_limit: 350             # of 885 (100 % duty): the grip strength
  pwm_per_rad: 600.0         # pwm mode: the largest gain (PWM per radian of position error)
  pwm_settle_fraction: 0.5   # pwm mode: at most this share of the error closed per period
  pwm_deadband_rad: 0.01     # pwm mode: Goal PWM 0 this close to the target

poses:
  sleep: [0.0, -1.88, 1.50, 0.80, 0.0]  # folded on its rest; torque can go off here
  home: [0.0, 0.0, 0.0, 0.0, 0.0]
  reset: [0.0, -0.40, 0.60, 0.70, 0.0]  # each episode's start: above the table
