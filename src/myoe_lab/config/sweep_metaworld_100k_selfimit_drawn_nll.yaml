# Issue 13, a variant of sweep_metaworld_100k_selfimit_drawn.yaml: the expert term as MBC's
# negative log-likelihood of the target action (behaviour.expert_loss: nll) instead of the
# squared error of the policy mean. Why: on coffee-pull, MYOE's clone after the 1,200
# pretraining updates succeeded in 0.10 and 0.00 of 20 evals against MBC's 0.45 and 0.40, and
# with nll in 0.45 and 0.75 (docs/results/clone-probe-coffee-pull/); the question is whether
# the better clone carries through a 100k run there, and what it costs on the other rows
# (on coffee-push with the paper's mask nll was clearly worse over the first 205 evals).
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k_selfimit_drawn_nll.yaml --root docs/results
base: sweep_metaworld_100k_selfimit_drawn.yaml
name: metaworld-100k-selfimit-drawn-nll
protocol:
  config_overrides:
    behaviour.expert_loss: nll
