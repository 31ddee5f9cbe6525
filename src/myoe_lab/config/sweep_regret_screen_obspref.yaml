# Issue 29's screening, one regret form against sweep_regret_screen.yaml's default: the obs-
# reading policy also reads the preference state s^p.
#   ./myoe run myoe_lab sweep --config sweep_regret_screen_obspref.yaml --root docs/results/regret
base: sweep_regret_screen.yaml
name: screen-obspref
agents: [myoe]
protocol:
  config_overrides:
    heads.policy_input: obs_pref
