rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    myoe.episodes: '[{"actions": 97, "boundary": "flags", "bytes": 66467, "complete": true, "end": "success_cut", "end_ns": 1797274334386024963, "episode_id": 2, "file": "button-press-v3_0.mcap", "first_step": 0, "index": 0, "last_step": 72, "messages": 267, "observations": 73, "problem": "", "start_ns": 1797274332644470741, "success": true}, {"actions": 97, "boundary": "flags", "bytes": 66148, "complete": true, "end": "success_cut", "end_ns": 1797274343074273040, "episode_id": 3, "file": "button-press-v3_1.mcap", "first_step": 0, "index": 1, "last_step": 71, "messages": 266, "observations": 72, "problem": "", "start_ns": 1797274341189114549, "success": true}, {"actions": 103, "boundary": "flags", "bytes": 70145, "complete": true, "end": "success_cut", "end_ns": 1797274351483087559, "episode_id": 4, "file": "button-press-v3_2.mcap", "first_step": 0, "index": 2, "last_step": 73, "messages": 280, "observations": 74, "problem": "", "start_ns": 1797274349972326303, "success": true}, {"actions": 118, "boundary": "flags", "bytes": 69445, "complete": true, "end": "success_cut", "end_ns": 1797274359487206958, "episode_id": 5, "file": "button-press-v3_3.mcap", "first_step": 0, "index": 3, "last_step": 69, "messages": 306, "observations": 70, "problem": "", "start_ns": 1797274357672803036, "success": true}, {"actions": 109, "boundary": "flags", "bytes": 67564, "complete": true, "end": "success_cut", "end_ns": 1797274368088566639, "episode_id": 6, "file": "button-press-v3_4.mcap", "first_step": 0, "index": 4, "last_step": 70, "messages": 289, "observations": 71, "problem": "", "start_ns": 1797274366418024804, "success": true}]'
    myoe.format: myoe-demo-bag-1
    myoe.robot: metaworld
    myoe.spec: '{"action_dim": 4, "action_high": [1.0, 1.0, 1.0, 1.0], "action_low": [-1.0, -1.0, -1.0, -1.0], "camera_names": ["corner2"], "control_rate_hz": 0.0, "goal_description": "button press", "goal_dim": 0, "image_height": 64, "image_width": 64, "joint_lower": [-3.050299882888794, -3.799999952316284, -3.04259991645813, -3.0439000129699707, -2.976099967956543, -2.976099967956543, -4.712399959564209], "joint_names": ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6"], "joint_upper": [3.050299882888794, -0.5, 3.04259991645813, 3.0439000129699707, 2.976099967956543, 2.976099967956543, 4.712399959564209], "max_episode_steps": 500, "robot": "metaworld", "state_dim": 39, "state_names": ["hand_x", "hand_y", "hand_z", "gripper", "object_0", "object_1", "object_2", "object_3", "object_4", "object_5", "object_6", "object_7", "object_8", "object_9", "object_10", "object_11", "object_12", "object_13", "prev_hand_x", "prev_hand_y", "prev_hand_z", "prev_gripper", "prev_object_0", "prev_object_1", "prev_object_2", "prev_object_3", "prev_object_4", "prev_object_5", "prev_object_6", "prev_object_7", "prev_object_8", "prev_object_9", "prev_object_10", "prev_object_11", "prev_object_12", "prev_object_13", "goal_x", "goal_y", "goal_z"], "task": "button-press-v3"}'
    myoe.task: button-press-v3
    myoe.topics: '{"action": "/record_demos_6270/action", "observation": "/record_demos_6270/observation"}'
  duration:
    nanoseconds: 35444095898
  files:
  - duration:
      nanoseconds: 1741554222
    message_count: 267
    path: button-press-v3_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274332644470741
  - duration:
      nanoseconds: 1885158491
    message_count: 266
    path: button-press-v3_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274341189114549
  - duration:
      nanoseconds: 1510761256
    message_count: 280
    path: button-press-v3_2.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274349972326303
  - duration:
      nanoseconds: 1814403922
    message_count: 306
    path: button-press-v3_3.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274357672803036
  - duration:
      nanoseconds: 1670541835
    message_count: 289
    path: button-press-v3_4.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274366418024804
  message_count: 1408
  relative_file_paths:
  - button-press-v3_0.mcap
  - button-press-v3_1.mcap
  - button-press-v3_2.mcap
  - button-press-v3_3.mcap
  - button-press-v3_4.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797274332644470741
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 360
    topic_metadata:
      name: /record_demos_6270/observation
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
  - message_count: 524
    topic_metadata:
      name: /record_demos_6270/action
      offered_qos_profiles: []
      serialization_format: cdr
      type: myoe_msgs/msg/Action
      type_description_hash: RIHS01_92f437d3364619fcd998200fe978eeebd052aa6254c883e8d36b442b77118f88
  - message_count: 524
    topic_metadata:
      name: /record_demos_6270/joint_states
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
