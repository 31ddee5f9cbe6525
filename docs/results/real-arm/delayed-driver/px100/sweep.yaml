name: px100
agents:
- myoe
- dreamer_bc
- ppo_bc
- laifo
seeds:
- 0
- 1
- 2
- 3
protocol:
  env_steps: 0
  minutes: 0
  last_n: 20
  robot: px100
  preset: cpu
  episodes: 125
  eval_interval: 0
  episode_steps: 10
  demos: 5
  demo_shaking: 0.15
  runner: graph
tasks:
- px100-block-picking
