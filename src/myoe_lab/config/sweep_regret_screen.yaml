# Issue 29's screening of the preference regret: the shipped default (recipe selfimit, no
# per-cell overrides) against the regret-off ablation, at 40,000 training env steps on the two
# BC-hard rows where the 100k table's gap was largest, 3 seeds; the variants
# sweep_regret_screen_*.yaml each change one form. Every cell keeps its final checkpoint and
# replay (keep_model) for the regret probe (myoe_lab/regret_probe.py; not committed).
#   ./myoe run myoe_lab sweep --config sweep_regret_screen.yaml --root docs/results/regret
name: screen-default
agents: [myoe, myoe_noregret]
seeds: [0, 1, 2]
protocol:
  robot: metaworld
  preset: cpu
  device: cpu
  runner: in_process
  keep_model: true
  env_steps: 40000      # training env steps (267 episodes of 150)
  minutes: 240.0        # a cap only
  episode_steps: 150
  eval_interval: 5
  eval_episodes: 5
  last_n: 100           # success over the last 100 eval episodes; run.json also the first 100
  demos: 5
tasks:                  # BC floor (mean ± std over 3 seeds), see docs/bc_floor.md
  - coffee-pull-v3          # 0.33 ± 0.15
  - peg-unplug-side-v3      # 0.43 ± 0.15
