# Issue 31, the paper's real-arm table: 7Bot reach through sevenbot_driver on its emulated controller,
# 125 training episodes from 5 demos of 10 steps recorded with 0.15 rad of shaking, success
# (and return) over the last 20 training episodes, 4 seeds, at the arm's real rate (1 Hz, real
# time: ~30 min a cell; the cells wait on the arm, so several run at once).
#   ./myoe run myoe_lab sweep --config sweep_real_arm_sevenbot.yaml --root docs/results/real-arm --jobs 8
#   ./myoe run myoe_lab real_arm_table docs/results/real-arm
name: sevenbot
agents: [myoe, dreamer_bc, ppo_bc, mbc_rnn]
seeds: [0, 1, 2, 3]
protocol:
  robot: sevenbot
  preset: cpu
  episodes: 125
  env_steps: 0            # the episode budget alone (a sweep grid defaults to 15,000 steps)
  minutes: 0              # and 5 minutes
  eval_interval: 0        # no evaluation rounds: the headline reads the training episodes
  last_n: 20
  episode_steps: 10
  demos: 5
  demo_shaking: 0.15
  runner: graph
tasks:
  - reach
