# bringup: the learning graph for Meta-World button-press-v3 with state observations.
#   ./myoe run myoe_agent bringup --config bringup_button_press.yaml [--set key=value ...]
run_dir: runs/bringup-button-press-v3   # learner/ (checkpoints, metrics), replay/, logs
num_actors: 1                           # each actor gets its own sim bridge in /a<i>
agent:                                  # shared by every actor and the learner
  preset: cpu                           # tiny | cpu | pixels_cpu | paper_12m
  agent: myoe                           # myoe | dreamer_bc | mbc | mbc_rnn | mbc_vae | ppo_bc | laifo
  device: cpu                           # cuda with a GPU
robot:
  package: myoe_sim_bridge
  executable: sim_bridge
  parameters:
    robot: metaworld
    task: button-press-v3
    seed: 0
    max_episode_steps: 150
actor:
  parameters:
    eval_interval: 5                    # train episodes between evaluation rounds
    eval_episodes: 5
replay_server:
  parameters:
    demo_paths: []                      # converted demo files or directories (bag_to_episodes)
learner:
  parameters:
    publish_every: 20
    checkpoint_every_s: 300.0
