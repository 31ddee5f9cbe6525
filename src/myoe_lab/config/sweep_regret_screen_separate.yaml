# Issue 29's screening, one regret form against sweep_regret_screen.yaml's default: the
# reference's own preference GRU state (the 100k table's form), whose prior does not see the
# actions.
#   ./myoe run myoe_lab sweep --config sweep_regret_screen_separate.yaml --root docs/results/regret
base: sweep_regret_screen.yaml
name: screen-separate
agents: [myoe]
protocol:
  config_overrides:
    ssm.preference_core: separate
