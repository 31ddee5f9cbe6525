# The Meta-World sweep of docs/results.md: MYOE against Drm-BC, MBC and PPO-BC, CPU-sized.
#   ./myoe run myoe_agent sweep --config sweep_metaworld.yaml --dry-run   # cells, estimate
#   ./myoe run myoe_agent sweep --config sweep_metaworld.yaml             # resumable
#   ./myoe run myoe_agent report runs/sweeps/metaworld --bc-floor docs/bc_floor.csv \
#       --out docs/results
# Tasks chosen from the BC-floor measurement (docs/bc_floor.md: plain BC from the same five
# demos, 3 seeds x 50 episodes): six where BC alone stays under 0.7 with perfect demos, and two
# that BC solves with perfect demos (1.00) but not with noisy ones (expert action noise std
# 0.6: 0.5-0.6, while the noisy demos themselves still succeed), the paper's imperfect-demo
# setting. Scripted experts succeed on all eight at 150 steps. Tasks BC already solves (drawer-
# open, window-close, ...) would make a table that says nothing about MYOE.
name: metaworld
agents: [myoe, dreamer_bc, mbc, ppo_bc]   # ppo_bc arrives with issue 7's baselines
seeds: [0, 1]
protocol:
  robot: metaworld
  preset: cpu
  device: cpu
  env_steps: 12000      # training env steps per run (80 episodes); the paper: 1e6
  minutes: 10.0         # a cap only: myoe needs ~5 min for 12000 steps on 2 cores, mbc ~2.5
  episode_steps: 150
  eval_interval: 5      # an eval round of 5 deterministic episodes after every 5 train ones
  eval_episodes: 5
  last_n: 20            # headline: success over the last 20 eval episodes (paper: 100 of 1e6
                        # steps; 80 eval episodes is all a 12000-step run has)
  demos: 5
tasks:                  # BC floor with perfect demos (mean over 3 seeds), see docs/bc_floor.md
  - handle-pull-v3          # 0.47
  - coffee-push-v3          # 0.48
  - peg-unplug-side-v3      # 0.54
  - reach-wall-v3           # 0.26
  - handle-pull-side-v3     # 0.68
  - coffee-pull-v3          # 0.33
  - {task: window-open-v3, demo_noise: 0.6}     # 1.00 with perfect demos
  - {task: coffee-button-v3, demo_noise: 0.6}   # 1.00 with perfect demos
