# Parameters of the learner node (ros2 run myoe_agent learner --ros-args --params-file ...).
/**:
  ros__parameters:
    preset: cpu
    agent: myoe
    recipe: selfimit
    device: cpu                 # cuda with a GPU
    agent_seed: 0
    torch_threads: 1            # torch CPU threads (0: one per core); 1 keeps the graph fed on 2 cores
    config_overrides: "{}"
    run_dir: runs/default       # checkpoints/, metrics.csv, tb/
    publish_every: 20           # updates between weight publications
    checkpoint_every_s: 300.0
    keep_checkpoints: 2
    max_updates: 0              # 0: until shut down
    use_positive_table: true    # also one update on a positive-table batch per step
    prefetch_depth: 2           # next updates' batches sampled while one trains (0: between)
    log_every_s: 10.0
    tensorboard: true
    spec_file: ""               # RobotSpec JSON instead of the robot's get_spec
    spec_service: get_spec
    replay_namespace: /replay
