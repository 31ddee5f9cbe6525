rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    myoe.episodes: '[{"actions": 139, "boundary": "flags", "bytes": 83043, "complete": true, "end": "success_cut", "end_ns": 1797274401948286291, "episode_id": 2, "file": "drawer-open-v3_0.mcap", "first_step": 0, "index": 0, "last_step": 99, "messages": 378, "observations": 100, "problem": "", "start_ns": 1797274399745546701, "success": true}, {"actions": 137, "boundary": "flags", "bytes": 83427, "complete": true, "end": "success_cut", "end_ns": 1797274409348729442, "episode_id": 3, "file": "drawer-open-v3_1.mcap", "first_step": 0, "index": 1, "last_step": 101, "messages": 376, "observations": 102, "problem": "", "start_ns": 1797274407363226858, "success": true}, {"actions": 134, "boundary": "flags", "bytes": 91609, "complete": true, "end": "success_cut", "end_ns": 1797274416937719716, "episode_id": 4, "file": "drawer-open-v3_2.mcap", "first_step": 0, "index": 2, "last_step": 102, "messages": 371, "observations": 103, "problem": "", "start_ns": 1797274414669544090, "success": true}, {"actions": 147, "boundary": "flags", "bytes": 88691, "complete": true, "end": "success_cut", "end_ns": 1797274424944773955, "episode_id": 5, "file": "drawer-open-v3_3.mcap", "first_step": 0, "index": 3, "last_step": 98, "messages": 393, "observations": 99, "problem": "", "start_ns": 1797274423272227954, "success": true}, {"actions": 138, "boundary": "flags", "bytes": 83664, "complete": true, "end": "success_cut", "end_ns": 1797274432142190765, "episode_id": 6, "file": "drawer-open-v3_4.mcap", "first_step": 0, "index": 4, "last_step": 96, "messages": 373, "observations": 97, "problem": "", "start_ns": 1797274430484636874, "success": true}]'
    myoe.format: myoe-demo-bag-1
    myoe.robot: metaworld
    myoe.spec: '{"action_dim": 4, "action_high": [1.0, 1.0, 1.0, 1.0], "action_low": [-1.0, -1.0, -1.0, -1.0], "camera_names": ["corner2"], "control_rate_hz": 0.0, "goal_description": "drawer open", "goal_dim": 0, "image_height": 64, "image_width": 64, "joint_lower": [-3.050299882888794, -3.799999952316284, -3.04259991645813, -3.0439000129699707, -2.976099967956543, -2.976099967956543, -4.712399959564209], "joint_names": ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6"], "joint_upper": [3.050299882888794, -0.5, 3.04259991645813, 3.0439000129699707, 2.976099967956543, 2.976099967956543, 4.712399959564209], "max_episode_steps": 500, "robot": "metaworld", "state_dim": 39, "state_names": ["hand_x", "hand_y", "hand_z", "gripper", "object_0", "object_1", "object_2", "object_3", "object_4", "object_5", "object_6", "object_7", "object_8", "object_9", "object_10", "object_11", "object_12", "object_13", "prev_hand_x", "prev_hand_y", "prev_hand_z", "prev_gripper", "prev_object_0", "prev_object_1", "prev_object_2", "prev_object_3", "prev_object_4", "prev_object_5", "prev_object_6", "prev_object_7", "prev_object_8", "prev_object_9", "prev_object_10", "prev_object_11", "prev_object_12", "prev_object_13", "goal_x", "goal_y", "goal_z"], "task": "drawer-open-v3"}'
    myoe.task: drawer-open-v3
    myoe.topics: '{"action": "/record_demos_7157/action", "observation": "/record_demos_7157/observation"}'
  duration:
    nanoseconds: 32396644064
  files:
  - duration:
      nanoseconds: 2202739590
    message_count: 378
    path: drawer-open-v3_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274399745546701
  - duration:
      nanoseconds: 1985502584
    message_count: 376
    path: drawer-open-v3_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274407363226858
  - duration:
      nanoseconds: 2268175626
    message_count: 371
    path: drawer-open-v3_2.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274414669544090
  - duration:
      nanoseconds: 1672546001
    message_count: 393
    path: drawer-open-v3_3.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274423272227954
  - duration:
      nanoseconds: 1657553891
    message_count: 373
    path: drawer-open-v3_4.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274430484636874
  message_count: 1891
  relative_file_paths:
  - drawer-open-v3_0.mcap
  - drawer-open-v3_1.mcap
  - drawer-open-v3_2.mcap
  - drawer-open-v3_3.mcap
  - drawer-open-v3_4.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797274399745546701
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 501
    topic_metadata:
      name: /record_demos_7157/observation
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
  - message_count: 695
    topic_metadata:
      name: /record_demos_7157/action
      offered_qos_profiles: []
      serialization_format: cdr
      type: myoe_msgs/msg/Action
      type_description_hash: RIHS01_92f437d3364619fcd998200fe978eeebd052aa6254c883e8d36b442b77118f88
  - message_count: 695
    topic_metadata:
      name: /record_demos_7157/joint_states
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
