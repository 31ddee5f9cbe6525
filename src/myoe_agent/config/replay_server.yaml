# Parameters of the replay server node (ros2 run myoe_agent replay_server --ros-args
# --params-file replay_server.yaml). Defaults follow the reference implementation.
/**:
  ros__parameters:
    directory: runs/default/replay  # episodes/, pending/, corrupt/, spec.json (created)
    spec_file: ""                   # RobotSpec JSON; "" asks <robot_namespace>/get_spec
    robot_namespace: ""             # e.g. /a0 (bringup's first robot)
    demo_paths: []                  # expert episode files or directories (core.episode_io
                                    # format); loaded at every start, never copied
    capacity: 500000                # main table, steps; FIFO eviction of whole episodes
    positive_capacity: 500000       # successful + expert episodes; experts never evicted
    samples_per_insert: 32.0        # train ratio (sampled steps per inserted step); 0: off.
                                    # The bringup sets it from the agent's runtime.train_ratio;
                                    # a learner of another ratio refuses to train
    min_size_to_sample: 64          # main-table steps before any sampling
    error_buffer: 4096.0            # sampled steps the learner may run ahead of the ratio
    max_sample_wait_s: 10.0         # cap on Sample.timeout_s and MayInsert.timeout_s
    max_batch_steps: 1048576        # a sample of more steps (B x T) is refused
    on_corrupt: quarantine          # corrupt file at start: quarantine (corrupt/) or fail
    seed: 0                         # sampling seed
    label_discount: 0.999           # preference labels (core/labels.py)
    label_threshold: 0.001
    label_failure_decay: 0.97
    label_expert_needs_success: false  # true: reference behaviour for failed expert episodes
