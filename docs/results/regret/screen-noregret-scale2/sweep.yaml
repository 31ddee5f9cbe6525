name: screen-noregret-scale2
agents:
- myoe_noregret
seeds:
- 0
- 1
- 2
protocol:
  env_steps: 40000
  minutes: 240.0
  last_n: 100
  robot: metaworld
  preset: cpu
  device: cpu
  runner: in_process
  keep_model: true
  episode_steps: 150
  eval_interval: 5
  eval_episodes: 5
  demos: 5
  config_overrides:
    behaviour.reward_scale: 2.0
tasks:
- coffee-pull-v3
- peg-unplug-side-v3
