# The 100,000-step table of issue 13: the seven rows of sweep_metaworld.yaml, MYOE against
# Drm-BC and MBC (PPO-BC where time allows: --agents), 2 seeds, every agent with the same demo
# bootstrap and the settings of the best 40,000-step ablation cells for MYOE (the main job's
# settings for handle-pull-v3; options an agent does not have are ignored by it).
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k.yaml --dry-run   # cells, estimate
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k.yaml --root docs/results  # resumable
#   ./myoe run myoe_lab report docs/results/metaworld-100k --bc-floor docs/bc_floor.csv \
#       --out docs/results/metaworld-100k
# (a cell's run.json and results.csv under docs/results/metaworld-100k are what to commit)
# Cells run in one process (runner: in_process, myoe_lab/in_process_run.py: the graph's parts,
# schedule and files without DDS), about a quarter of the graph's cost on 2 cores; two sweeps
# with disjoint --agents use the two cores. Cost: see the dry run, which learns the rate from
# the cells already done.
name: metaworld-100k
agents: [myoe, dreamer_bc, mbc]
seeds: [0, 1]
protocol:
  robot: metaworld
  preset: cpu
  recipe: bootstrap
  device: cpu
  runner: in_process  # the graph's parts in one process (evaluate --runner)
  env_steps: 100000     # training env steps per run (667 episodes of 150)
  minutes: 240.0        # a cap only
  episode_steps: 150
  eval_interval: 5      # an eval round of 5 deterministic episodes after every 5 train ones
  eval_episodes: 5
  last_n: 100           # headline: success over the last 100 eval episodes, as in the paper
  demos: 5
  config_overrides:
    runtime.pretrain_updates: 1200
    heads.value_loss: twohot
    heads.reward_loss: twohot
    behaviour.repval_scale: 0.3
    ssm.preference_core: separate
tasks:                  # BC floor (mean ± std over 3 seeds), see docs/bc_floor.md
  - coffee-push-v3          # 0.48 ± 0.11
  - peg-unplug-side-v3      # 0.43 ± 0.15
  - reach-wall-v3           # 0.24 ± 0.04
  - coffee-pull-v3          # 0.33 ± 0.15
  - {task: window-open-v3, demo_noise: 0.6}   # 0.69 ± 0.24 (0.99 with perfect demos)
  - {task: handle-pull-v3, demo_noise: 0.3}   # 0.22 ± 0.04 (0.47 with perfect demos)
  - handle-pull-v3          # 0.47 ± 0.07
