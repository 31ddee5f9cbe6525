rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    myoe.episodes: '[{"actions": 67, "boundary": "flags", "bytes": 76924, "complete": true, "end": "success_cut", "end_ns": 1797274706079993478, "episode_id": 2, "file": "Lift_0.mcap", "first_step": 0, "index": 0, "last_step": 45, "messages": 181, "observations": 46, "problem": "", "start_ns": 1797274704311608394, "success": true}, {"actions": 58, "boundary": "flags", "bytes": 78428, "complete": true, "end": "success_cut", "end_ns": 1797274746873275551, "episode_id": 3, "file": "Lift_1.mcap", "first_step": 0, "index": 1, "last_step": 45, "messages": 163, "observations": 46, "problem": "", "start_ns": 1797274744236295354, "success": true}, {"actions": 59, "boundary": "flags", "bytes": 75015, "complete": true, "end": "success_cut", "end_ns": 1797274789755866982, "episode_id": 4, "file": "Lift_2.mcap", "first_step": 0, "index": 2, "last_step": 45, "messages": 164, "observations": 46, "problem": "", "start_ns": 1797274787066631594, "success": true}, {"actions": 60, "boundary": "flags", "bytes": 76628, "complete": true, "end": "success_cut", "end_ns": 1797274825544104485, "episode_id": 5, "file": "Lift_3.mcap", "first_step": 0, "index": 3, "last_step": 45, "messages": 166, "observations": 46, "problem": "", "start_ns": 1797274822763018836, "success": true}, {"actions": 62, "boundary": "flags", "bytes": 77923, "complete": true, "end": "success_cut", "end_ns": 1797274862842785623, "episode_id": 6, "file": "Lift_4.mcap", "first_step": 0, "index": 4, "last_step": 46, "messages": 171, "observations": 47, "problem": "", "start_ns": 1797274860764551507, "success": true}]'
    myoe.format: myoe-demo-bag-1
    myoe.robot: robosuite
    myoe.spec: '{"action_dim": 7, "action_high": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], "action_low": [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0], "camera_names": ["agentview"], "control_rate_hz": 0.0, "goal_description": "lift the cube", "goal_dim": 0, "image_height": 64, "image_width": 64, "joint_lower": [-2.8973000049591064, -1.7627999782562256, -2.8973000049591064, -3.0717999935150146, -2.8973000049591064, -0.017500000074505806, -2.8973000049591064, 0.0, -0.03999999910593033], "joint_names": ["robot0_joint1", "robot0_joint2", "robot0_joint3", "robot0_joint4", "robot0_joint5", "robot0_joint6", "robot0_joint7", "gripper0_right_finger_joint1", "gripper0_right_finger_joint2"], "joint_upper": [2.8973000049591064, 1.7627999782562256, 2.8973000049591064, -0.0697999969124794, 2.8973000049591064, 3.752500057220459, 2.8973000049591064, 0.03999999910593033, 0.0], "max_episode_steps": 1000, "robot": "robosuite", "state_dim": 60, "state_names": ["cube_pos_0", "cube_pos_1", "cube_pos_2", "cube_quat_0", "cube_quat_1", "cube_quat_2", "cube_quat_3", "gripper_to_cube_pos_0", "gripper_to_cube_pos_1", "gripper_to_cube_pos_2", "robot0_joint_pos_0", "robot0_joint_pos_1", "robot0_joint_pos_2", "robot0_joint_pos_3", "robot0_joint_pos_4", "robot0_joint_pos_5", "robot0_joint_pos_6", "robot0_joint_pos_cos_0", "robot0_joint_pos_cos_1", "robot0_joint_pos_cos_2", "robot0_joint_pos_cos_3", "robot0_joint_pos_cos_4", "robot0_joint_pos_cos_5", "robot0_joint_pos_cos_6", "robot0_joint_pos_sin_0", "robot0_joint_pos_sin_1", "robot0_joint_pos_sin_2", "robot0_joint_pos_sin_3", "robot0_joint_pos_sin_4", "robot0_joint_pos_sin_5", "robot0_joint_pos_sin_6", "robot0_joint_vel_0", "robot0_joint_vel_1", "robot0_joint_vel_2", "robot0_joint_vel_3", "robot0_joint_vel_4", "robot0_joint_vel_5", "robot0_joint_vel_6", "robot0_joint_acc_0", "robot0_joint_acc_1", "robot0_joint_acc_2", "robot0_joint_acc_3", "robot0_joint_acc_4", "robot0_joint_acc_5", "robot0_joint_acc_6", "robot0_eef_pos_0", "robot0_eef_pos_1", "robot0_eef_pos_2", "robot0_eef_quat_0", "robot0_eef_quat_1", "robot0_eef_quat_2", "robot0_eef_quat_3", "robot0_eef_quat_site_0", "robot0_eef_quat_site_1", "robot0_eef_quat_site_2", "robot0_eef_quat_site_3", "robot0_gripper_qpos_0", "robot0_gripper_qpos_1", "robot0_gripper_qvel_0", "robot0_gripper_qvel_1"], "task": "Lift"}'
    myoe.task: Lift
    myoe.topics: '{"action": "/record_demos_11205/action", "observation": "/record_demos_11205/observation"}'
  duration:
    nanoseconds: 158531177229
  files:
  - duration:
      nanoseconds: 1768385084
    message_count: 181
    path: Lift_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274704311608394
  - duration:
      nanoseconds: 2636980197
    message_count: 163
    path: Lift_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274744236295354
  - duration:
      nanoseconds: 2689235388
    message_count: 164
    path: Lift_2.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274787066631594
  - duration:
      nanoseconds: 2781085649
    message_count: 166
    path: Lift_3.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274822763018836
  - duration:
      nanoseconds: 2078234116
    message_count: 171
    path: Lift_4.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274860764551507
  message_count: 845
  relative_file_paths:
  - Lift_0.mcap
  - Lift_1.mcap
  - Lift_2.mcap
  - Lift_3.mcap
  - Lift_4.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797274704311608394
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 231
    topic_metadata:
      name: /record_demos_11205/observation
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: myoe_msgs/msg/Observation
      type_description_hash: RIHS01_bdeeba590db72ce625fcca20237e91e582fb27aabf1f50cfe7c824acffd76a66
  - message_count: 306
    topic_metadata:
      name: /record_demos_11205/action
      offered_qos_profiles: []
      serialization_format: cdr
      type: myoe_msgs/msg/Action
      type_description_hash: RIHS01_92f437d3364619fcd998200fe978eeebd052aa6254c883e8d36b442b77118f88
  - message_count: 308
    topic_metadata:
      name: /record_demos_11205/joint_states
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
