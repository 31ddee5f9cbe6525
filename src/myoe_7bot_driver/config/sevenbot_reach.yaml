# sevenbot_driver for the paper's reach task: 10-step episodes, one action per second.
#   ./myoe run myoe_7bot_driver sevenbot_driver --ros-args --params-file <this file> [-p k:=v]
# Every parameter is listed with its default where this file does not change it; the robot
# itself (joints, offsets, limits, poses) is described in sevenbot.yaml beside this file.
/**/sevenbot_driver:
  ros__parameters:
    port: ""                    # empty: sevenbot.yaml's (/dev/tty7bot)
    baud_rate: 115200
    serial_retries: 3
    feedback_rate_hz: 50        # angle feedback frames per second (1..50)
    emulate: false              # true: an emulated 7Bot controller in this process
    mode: control               # control, or teach (forceless, recovered actions on demo_action)
    task: reach
    target: [0.4, 0.5, 0.3, 0.0, -0.3, 0.0]  # radians, the six arm joints
    tolerance_rad: 0.0873       # success: every arm joint within 5 degrees of the target
    target_noise_rad: 0.0       # > 0: a new target per episode within +- this
    reward_type: sparse         # sparse (success - 1) or dense (minus the largest joint error)
    control_rate_hz: 1.0        # the paper: 10 steps per episode
    max_episode_steps: 10
    end_on_success: true
    watchdog_timeout_s: 1.5
    speed_scale: 1.0
    reset_pose: []              # empty: sevenbot.yaml's reset pose
    reset_speed_rad_s: 0.5
    reset_tolerance_rad: 0.05
    reset_timeout_s: 20.0
    teach_lookahead_steps: 1
    teach_action_topic: demo_action
    shutdown_mode: hold         # hold | sleep (sleep pose, then forceless) | torque_off
    reboot_on_reset: false      # no effect: the 7Bot reports no servo hardware errors
    max_consecutive_errors: 5
    rearm_after_reads: 10       # a lost servo (unplugged) answering again this many reads: re-armed (0: rearm service only)
    camera_device: ""
    camera_name: front
    image_height: 64
    image_width: 64
    camera_fps: 30.0
    diagnostics_period_s: 1.0
