# px100_driver for the paper's block picking: 10-step episodes, one action per second.
#   ./myoe run myoe_px100_driver px100_driver --ros-args --params-file <this file> [-p k:=v ...]
# Every parameter is listed with its default where this file does not change it; the robot
# itself (joints, limits, poses, servo IDs) is described in px100.yaml beside this file.
/**/px100_driver:
  ros__parameters:
    port: ""                    # empty: px100.yaml's (/dev/ttyDXL)
    baud_rate: 0                # 0: px100.yaml's (1000000)
    serial_retries: 3           # retries of a failed bus transaction
    latency_timer_ms: 16.0      # the U2D2's USB latency timer: a reply is awaited 2x this + 2 ms
                                # (at least 50 ms with emulate: the emulator is a thread here)
    emulate: false              # true: an emulated servo bus in this process, no arm needed
    mode: control               # control, or teach (torque off, recovered actions on demo_action)
    task: block_picking
    control_rate_hz: 1.0        # the paper: 10 steps per episode
    max_episode_steps: 10
    end_on_success: true        # a task_success message ends the episode (is_terminal)
    watchdog_timeout_s: 1.5     # hold position when no action came for this long (> 1 period)
    speed_scale: 1.0            # fraction of px100.yaml's max_velocity actions may use
    reset_pose: []              # empty: px100.yaml's reset pose
    reset_speed_rad_s: 0.5      # reset and sleep motions
    reset_tolerance_rad: 0.05
    reset_timeout_s: 20.0
    teach_lookahead_steps: 1    # teach: action of step t = position observed at t + 1
    teach_action_topic: demo_action
    shutdown_mode: sleep        # hold | sleep (sleep pose, then torque off; not reached: torque
                                # stays on) | torque_off
    reboot_on_reset: false      # true: a reset reboots a servo with a hardware error (overload)
    max_consecutive_errors: 5
    rearm_after_reads: 10       # a lost servo (unplugged) answering again this many reads: re-armed (0: rearm service only)
    camera_device: ""           # e.g. /dev/video0 to put a camera image in every observation
    camera_name: front
    image_height: 64
    image_width: 64
    camera_fps: 30.0
    diagnostics_period_s: 1.0
