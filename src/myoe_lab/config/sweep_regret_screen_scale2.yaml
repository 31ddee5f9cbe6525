# Issue 29's screening: does the separate core's lead come from the reward's scale? Under
# `ssm.preference_core: separate` r^p does not depend on the imagined actions, so the regret
# R = r^o - (r^p - r^o) gives r^o's action-dependent part twice its weight against the entropy
# term. This grid gives the ablation that weight without any regret: myoe_noregret (R = r^o +
# alpha H, the preference branch still trained) with r^o doubled, on the shared core.
#   ./myoe run myoe_lab sweep --config sweep_regret_screen_scale2.yaml --root docs/results/regret
base: sweep_regret_screen.yaml
name: screen-noregret-scale2
agents: [myoe_noregret]
protocol:
  config_overrides:
    behaviour.reward_scale: 2.0
