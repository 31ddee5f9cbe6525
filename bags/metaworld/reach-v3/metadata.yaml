rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    myoe.episodes: '[{"actions": 96, "boundary": "flags", "bytes": 56587, "complete": true, "end": "success_cut", "end_ns": 1797274507708753548, "episode_id": 2, "file": "reach-v3_0.mcap", "first_step": 0, "index": 0, "last_step": 52, "messages": 245, "observations": 53, "problem": "", "start_ns": 1797274505938390861, "success": true}, {"actions": 106, "boundary": "flags", "bytes": 59589, "complete": true, "end": "success_cut", "end_ns": 1797274514110765912, "episode_id": 3, "file": "reach-v3_1.mcap", "first_step": 0, "index": 1, "last_step": 54, "messages": 267, "observations": 55, "problem": "", "start_ns": 1797274512852660768, "success": true}, {"actions": 87, "boundary": "flags", "bytes": 50911, "complete": true, "end": "success_cut", "end_ns": 1797274520716355805, "episode_id": 4, "file": "reach-v3_2.mcap", "first_step": 0, "index": 2, "last_step": 44, "messages": 220, "observations": 45, "problem": "", "start_ns": 1797274519576685255, "success": true}, {"actions": 104, "boundary": "flags", "bytes": 63435, "complete": true, "end": "success_cut", "end_ns": 1797274529018431231, "episode_id": 5, "file": "reach-v3_3.mcap", "first_step": 0, "index": 3, "last_step": 71, "messages": 281, "observations": 72, "problem": "", "start_ns": 1797274527518048881, "success": true}, {"actions": 90, "boundary": "flags", "bytes": 58519, "complete": true, "end": "success_cut", "end_ns": 1797274536818839279, "episode_id": 6, "file": "reach-v3_4.mcap", "first_step": 0, "index": 4, "last_step": 62, "messages": 243, "observations": 63, "problem": "", "start_ns": 1797274535115691480, "success": true}]'
    myoe.format: myoe-demo-bag-1
    myoe.robot: metaworld
    myoe.spec: '{"action_dim": 4, "action_high": [1.0, 1.0, 1.0, 1.0], "action_low": [-1.0, -1.0, -1.0, -1.0], "camera_names": ["corner2"], "control_rate_hz": 0.0, "goal_description": "reach", "goal_dim": 0, "image_height": 64, "image_width": 64, "joint_lower": [-3.050299882888794, -3.799999952316284, -3.04259991645813, -3.0439000129699707, -2.976099967956543, -2.976099967956543, -4.712399959564209], "joint_names": ["right_j0", "right_j1", "right_j2", "right_j3", "right_j4", "right_j5", "right_j6"], "joint_upper": [3.050299882888794, -0.5, 3.04259991645813, 3.0439000129699707, 2.976099967956543, 2.976099967956543, 4.712399959564209], "max_episode_steps": 500, "robot": "metaworld", "state_dim": 39, "state_names": ["hand_x", "hand_y", "hand_z", "gripper", "object_0", "object_1", "object_2", "object_3", "object_4", "object_5", "object_6", "object_7", "object_8", "object_9", "object_10", "object_11", "object_12", "object_13", "prev_hand_x", "prev_hand_y", "prev_hand_z", "prev_gripper", "prev_object_0", "prev_object_1", "prev_object_2", "prev_object_3", "prev_object_4", "prev_object_5", "prev_object_6", "prev_object_7", "prev_object_8", "prev_object_9", "prev_object_10", "prev_object_11", "prev_object_12", "prev_object_13", "goal_x", "goal_y", "goal_z"], "task": "reach-v3"}'
    myoe.task: reach-v3
    myoe.topics: '{"action": "/record_demos_8878/action", "observation": "/record_demos_8878/observation"}'
  duration:
    nanoseconds: 30880448418
  files:
  - duration:
      nanoseconds: 1770362687
    message_count: 245
    path: reach-v3_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274505938390861
  - duration:
      nanoseconds: 1258105144
    message_count: 267
    path: reach-v3_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274512852660768
  - duration:
      nanoseconds: 1139670550
    message_count: 220
    path: reach-v3_2.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274519576685255
  - duration:
      nanoseconds: 1500382350
    message_count: 281
    path: reach-v3_3.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274527518048881
  - duration:
      nanoseconds: 1703147799
    message_count: 243
    path: reach-v3_4.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274535115691480
  message_count: 1256
  relative_file_paths:
  - reach-v3_0.mcap
  - reach-v3_1.mcap
  - reach-v3_2.mcap
  - reach-v3_3.mcap
  - reach-v3_4.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797274505938390861
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 288
    topic_metadata:
      name: /record_demos_8878/observation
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
  - message_count: 483
    topic_metadata:
      name: /record_demos_8878/action
      offered_qos_profiles: []
      serialization_format: cdr
      type: myoe_msgs/msg/Action
      type_description_hash: RIHS01_92f437d3364619fcd998200fe978eeebd052aa6254c883e8d36b442b77118f88
  - message_count: 485
    topic_metadata:
      name: /record_demos_8878/joint_states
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
