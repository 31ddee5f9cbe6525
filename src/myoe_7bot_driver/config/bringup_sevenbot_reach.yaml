# bringup: the learning graph on a 7Bot reaching a target joint configuration (the paper's
# real-robot task: 125 training episodes from 5 demos of 10 steps, success over the last 20).
#   ./myoe run myoe_agent bringup --config <share of myoe_7bot_driver>/config/bringup_sevenbot_reach.yaml
#   (or the path src/myoe_7bot_driver/config/bringup_sevenbot_reach.yaml in this workspace)
#   --set robot.parameters.emulate=true --set replay_server.parameters.demo_paths=[]
#                                          tries it on the emulated arm, without demos
run_dir: runs/bringup-7bot-reach
num_actors: 1                      # one arm: the robot runs in /a0
agent:
  preset: cpu                      # state observations (joint angles + target)
  agent: myoe
  device: cpu
robot:
  package: myoe_7bot_driver
  executable: sevenbot_driver
  parameters:                      # see sevenbot_reach.yaml for all of them
    port: ""                       # empty: /dev/tty7bot (udev/99-myoe-robots.rules)
    control_rate_hz: 1.0           # 10-step episodes, one action per second
    max_episode_steps: 10
    watchdog_timeout_s: 1.5
    target: [0.4, 0.5, 0.3, 0.0, -0.3, 0.0]
    tolerance_rad: 0.0873
    emulate: false
actor:
  parameters:
    max_episodes: 125              # the paper: 125 episodes, success over the last 20
    eval_interval: 0
replay_server:
  parameters:
    demo_paths: [runs/demos/7bot-reach]   # bag_to_episodes output of the five taught demos
learner:
  parameters:
    checkpoint_every_s: 300.0
