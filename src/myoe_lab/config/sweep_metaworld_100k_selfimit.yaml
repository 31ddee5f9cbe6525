# Issue 13, a variant of sweep_metaworld_100k.yaml: MYOE whose expert term (eq. 13c) also
# clones the steps of its own successful episodes (behaviour.expert_mask: positive), as MBC
# clones them, with every other setting of the 100k table. The question it answers: does
# MYOE fall behind MBC at 100k because, with the paper's mask, it learns from its own
# successes only through the imagined advantage? (MBC is in sweep_metaworld_100k.yaml: it
# always clones its own successes, so its cells there are its cells here.)
name: metaworld-100k-selfimit
agents: [myoe, dreamer_bc]  # Drm-BC with the same mask: what the preference regret adds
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
    behaviour.expert_mask: positive  # the expert term also clones the agent's own successes (rho > 0), as MBC
tasks:                  # BC floor (mean ± std over 3 seeds), see docs/bc_floor.md
  - coffee-push-v3          # 0.48 ± 0.11
  - peg-unplug-side-v3      # 0.43 ± 0.15
  - reach-wall-v3           # 0.24 ± 0.04
  - coffee-pull-v3          # 0.33 ± 0.15
  - {task: window-open-v3, demo_noise: 0.6}   # 0.69 ± 0.24 (0.99 with perfect demos)
  - {task: handle-pull-v3, demo_noise: 0.3}   # 0.22 ± 0.04 (0.47 with perfect demos)
  - handle-pull-v3          # 0.47 ± 0.07
