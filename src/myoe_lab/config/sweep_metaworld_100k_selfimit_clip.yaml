# Issue 13, a variant of sweep_metaworld_100k_selfimit.yaml: the positive mask, with the expert
# term's mean compared as the agent emits it (behaviour.expert_clip: E[clip(a)] under the
# policy). Why: with the positive mask MYOE clones its own executed actions, which the agent
# clips to [-1, 1]; at the wide std it explores with, their mean is pulled towards 0 (0.64 for
# a mean of 1 at the initial std), and a mean fitted to them shrinks with every generation.
# On handle-pull the positive mask collapsed (1.00 in the first eval round, 0.19 at 100k).
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k_selfimit_clip.yaml --root docs/results
base: sweep_metaworld_100k_selfimit.yaml
name: metaworld-100k-selfimit-clip
agents: [myoe]
protocol:
  config_overrides:
    behaviour.expert_clip: true
