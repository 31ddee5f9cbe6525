# record_demo: records one robot's demonstrations into a rosbag2 MCAP bag (one file per episode).
#   ./myoe run myoe_agent record_demo --ros-args --params-file <this file> -p output:=bags/my-task
# The node's topics are relative: start it in the robot's namespace (-r __ns:=/robot1).
/**/record_demo:
  ros__parameters:
    output: ""                  # bag folder to create; empty: demo_<task>_<date>_<time> in the cwd
    boundaries: flags           # flags: episodes follow the robot's is_first/is_last;
                                # service: ~/start_episode and ~/stop_episode (std_srvs/Trigger)
    max_episodes: 0             # exit after this many complete episodes (0: until Ctrl-C)
    steps_after_success: -1     # end an episode this many steps after its first success (-1: off)
    close_delay_s: 0.5          # an ended episode's file stays open this long for late messages
    keep_incomplete: true       # keep incomplete episodes in the bag (the converter skips them)
    skip_episodes: 0            # leave out the first episodes (flags; DDS discovery warm-up)
    action_topic: action        # where the actions are (a teach-mode driver may use its own)
    record_joint_states: true   # sensor_msgs/JointState on joint_states
    record_cameras: false       # camera/<name>/image_raw too (the observation holds the images)
    compress: true              # zstd-compressed MCAP chunks (ros2 bag, Foxglove read them)
    progress_period_s: 2.0      # seconds between progress lines
