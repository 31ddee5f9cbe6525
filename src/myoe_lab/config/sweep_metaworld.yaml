# The Meta-World sweep of docs/results.md: MYOE against Drm-BC, MBC and PPO-BC, CPU-sized.
#   ./myoe run myoe_lab sweep --config sweep_metaworld.yaml --dry-run   # cells, estimate
#   ./myoe run myoe_lab sweep --config sweep_metaworld.yaml             # resumable
#   ./myoe run myoe_lab report runs/sweeps/metaworld --bc-floor docs/bc_floor.csv \
#       --out docs/results
# Tasks chosen from the BC-floor measurement (docs/bc_floor.md: plain BC from the same five
# demos, 3 seeds x 50 episodes): five where BC alone stays under 0.7 with perfect demos, and the
# paper's imperfect-demo setting (Gaussian noise on the expert's actions) on two: window-open,
# which BC solves with perfect demos (0.99) but not with noise std 0.6 (0.69 ± 0.24), and
# handle-pull, whose floor halves with noise std 0.3 (0.47 -> 0.22). On every chosen row the
# demos succeed, noisy ones included (15 of 15 over 3 seeds at 150 steps). Tasks BC already
# solves (drawer-open, window-close, ...) would make a table that says nothing about MYOE.
name: metaworld
agents: [myoe, dreamer_bc, mbc, ppo_bc]   # laifo, mbc_rnn, mbc_vae: --agents
seeds: [0, 1]
protocol:
  robot: metaworld
  preset: cpu
  # bootstrap: every agent pretrains on the demos and mixes them into its batches; the
  # 12,000-step sweep in docs/results.md ran before the bootstrap existed, as `paper` does
  recipe: bootstrap
  device: cpu
  env_steps: 12000      # training env steps per run (80 episodes); the paper: 1e6
  minutes: 10.0         # a cap only: a run took 40-175 s here (56 runs in 1 h 12 min, 2 cores)
  episode_steps: 150
  eval_interval: 5      # an eval round of 5 deterministic episodes after every 5 train ones
  eval_episodes: 5
  last_n: 20            # headline: success over the last 20 eval episodes (paper: 100 of 1e6
                        # steps; 80 eval episodes is all a 12000-step run has)
  demos: 5
tasks:                  # BC floor (mean ± std over 3 seeds), see docs/bc_floor.md
  - coffee-push-v3          # 0.48 ± 0.11
  - peg-unplug-side-v3      # 0.43 ± 0.15
  - reach-wall-v3           # 0.24 ± 0.04
  - coffee-pull-v3          # 0.33 ± 0.15
  - {task: window-open-v3, demo_noise: 0.6}   # 0.69 ± 0.24 (0.99 with perfect demos)
  - {task: handle-pull-v3, demo_noise: 0.3}   # 0.22 ± 0.04 (0.47 with perfect demos)
  - handle-pull-v3          # 0.47 ± 0.07 (last: the clean twin of the row above)
