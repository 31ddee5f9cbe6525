# Issue 29's screening, one regret form against sweep_regret_screen.yaml's default: the regret
# scaled to r^o's running std.
#   ./myoe run myoe_lab sweep --config sweep_regret_screen_norm.yaml --root docs/results/regret
base: sweep_regret_screen.yaml
name: screen-norm
agents: [myoe]
protocol:
  config_overrides:
    behaviour.regret_norm: true
