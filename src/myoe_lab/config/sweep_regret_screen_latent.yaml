# Issue 29's screening, one regret form against sweep_regret_screen.yaml's default: the regret as
# the distance between the imagined preference and representation priors.
#   ./myoe run myoe_lab sweep --config sweep_regret_screen_latent.yaml --root docs/results/regret
base: sweep_regret_screen.yaml
name: screen-latent
agents: [myoe]
protocol:
  config_overrides:
    behaviour.regret_form: latent
