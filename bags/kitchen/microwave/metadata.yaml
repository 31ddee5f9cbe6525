rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    myoe.episodes: '[{"actions": 115, "boundary": "flags", "bytes": 165398, "complete": true, "end": "success_cut", "end_ns": 1797274575520528378, "episode_id": 2, "file": "microwave_0.mcap", "first_step": 0, "index": 0, "last_step": 105, "messages": 337, "observations": 106, "problem": "", "start_ns": 1797274567214481154, "success": true}, {"actions": 171, "boundary": "flags", "bytes": 242328, "complete": true, "end": "success_cut", "end_ns": 1797274597507515721, "episode_id": 3, "file": "microwave_1.mcap", "first_step": 0, "index": 1, "last_step": 160, "messages": 503, "observations": 161, "problem": "", "start_ns": 1797274586604679515, "success": true}, {"actions": 132, "boundary": "flags", "bytes": 184425, "complete": true, "end": "success_cut", "end_ns": 1797274611665687807, "episode_id": 4, "file": "microwave_2.mcap", "first_step": 0, "index": 2, "last_step": 123, "messages": 388, "observations": 124, "problem": "", "start_ns": 1797274604217163311, "success": true}, {"actions": 181, "boundary": "flags", "bytes": 252016, "complete": true, "end": "success_cut", "end_ns": 1797274631514940502, "episode_id": 5, "file": "microwave_3.mcap", "first_step": 0, "index": 3, "last_step": 167, "messages": 530, "observations": 168, "problem": "", "start_ns": 1797274621459454970, "success": true}, {"actions": 176, "boundary": "flags", "bytes": 249894, "complete": true, "end": "success_cut", "end_ns": 1797274648374669475, "episode_id": 6, "file": "microwave_4.mcap", "first_step": 0, "index": 4, "last_step": 167, "messages": 520, "observations": 168, "problem": "", "start_ns": 1797274637813986092, "success": true}]'
    myoe.format: myoe-demo-bag-1
    myoe.robot: kitchen
    myoe.spec: '{"action_dim": 9, "action_high": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], "action_low": [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0], "camera_names": ["default"], "control_rate_hz": 0.0, "goal_description": "open the microwave door", "goal_dim": 0, "image_height": 64, "image_width": 64, "joint_lower": [-2.8973000049591064, -1.7627999782562256, -2.8973000049591064, -3.0717999935150146, -2.8973000049591064, -1.6572999954223633, -2.8973000049591064, 0.0, 0.0], "joint_names": ["robot:panda0_joint1", "robot:panda0_joint2", "robot:panda0_joint3", "robot:panda0_joint4", "robot:panda0_joint5", "robot:panda0_joint6", "robot:panda0_joint7", "robot:panda0_finger_joint1", "robot:panda0_finger_joint2"], "joint_upper": [2.8973000049591064, 1.7627999782562256, 2.8973000049591064, -0.4000000059604645, 2.8973000049591064, 2.1126999855041504, 2.8973000049591064, 0.03999999910593033, 0.03999999910593033], "max_episode_steps": 280, "robot": "kitchen", "state_dim": 59, "state_names": ["robot_qpos_0", "robot_qpos_1", "robot_qpos_2", "robot_qpos_3", "robot_qpos_4", "robot_qpos_5", "robot_qpos_6", "robot_qpos_7", "robot_qpos_8", "robot_qvel_0", "robot_qvel_1", "robot_qvel_2", "robot_qvel_3", "robot_qvel_4", "robot_qvel_5", "robot_qvel_6", "robot_qvel_7", "robot_qvel_8", "object_qpos_0", "object_qpos_1", "object_qpos_2", "object_qpos_3", "object_qpos_4", "object_qpos_5", "object_qpos_6", "object_qpos_7", "object_qpos_8", "object_qpos_9", "object_qpos_10", "object_qpos_11", "object_qpos_12", "object_qpos_13", "object_qpos_14", "object_qpos_15", "object_qpos_16", "object_qpos_17", "object_qpos_18", "object_qpos_19", "object_qpos_20", "object_qvel_0", "object_qvel_1", "object_qvel_2", "object_qvel_3", "object_qvel_4", "object_qvel_5", "object_qvel_6", "object_qvel_7", "object_qvel_8", "object_qvel_9", "object_qvel_10", "object_qvel_11", "object_qvel_12", "object_qvel_13", "object_qvel_14", "object_qvel_15", "object_qvel_16", "object_qvel_17", "object_qvel_18", "object_qvel_19"], "task": "microwave"}'
    myoe.task: microwave
    myoe.topics: '{"action": "/record_demos_9243/action", "observation": "/record_demos_9243/observation"}'
  duration:
    nanoseconds: 81160188321
  files:
  - duration:
      nanoseconds: 8306047224
    message_count: 337
    path: microwave_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274567214481154
  - duration:
      nanoseconds: 10902836206
    message_count: 503
    path: microwave_1.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274586604679515
  - duration:
      nanoseconds: 7448524496
    message_count: 388
    path: microwave_2.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274604217163311
  - duration:
      nanoseconds: 10055485532
    message_count: 530
    path: microwave_3.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274621459454970
  - duration:
      nanoseconds: 10560683383
    message_count: 520
    path: microwave_4.mcap
    starting_time:
      nanoseconds_since_epoch: 1797274637813986092
  message_count: 2278
  relative_file_paths:
  - microwave_0.mcap
  - microwave_1.mcap
  - microwave_2.mcap
  - microwave_3.mcap
  - microwave_4.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1797274567214481154
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 727
    topic_metadata:
      name: /record_demos_9243/observation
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
  - message_count: 775
    topic_metadata:
      name: /record_demos_9243/action
      offered_qos_profiles: []
      serialization_format: cdr
      type: myoe_msgs/msg/Action
      type_description_hash: RIHS01_92f437d3364619fcd998200fe978eeebd052aa6254c883e8d36b442b77118f88
  - message_count: 776
    topic_metadata:
      name: /record_demos_9243/joint_states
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
