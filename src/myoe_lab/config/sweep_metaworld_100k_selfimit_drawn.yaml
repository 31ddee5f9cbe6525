# Issue 13, a variant of sweep_metaworld_100k_selfimit.yaml: the positive mask, with the own
# rows' target the action as the policy drew it, before the agent clipped it to [-1, 1]
# (behaviour.expert_drawn). Why: expert_clip's E[clip(a)] undoes the pull of the clipped
# actions towards 0 only while the policy's std is the one they were drawn with (a mean of 0.9
# drawn at std 0.89 and refitted at std 0.3: 0.61, the plain mse's 0.60), and on the rows where
# the positive mask alone held, it scored lower on every seed; a mean fitted to the draws
# themselves is unbiased whatever the std was, and its pull on the policy is not weakened
# where a sample falls outside the bounds.
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k_selfimit_drawn.yaml --root docs/results
base: sweep_metaworld_100k_selfimit.yaml
name: metaworld-100k-selfimit-drawn
agents: [myoe, dreamer_bc]  # Drm-BC with the same options: what the preference regret adds
protocol:
  config_overrides:
    behaviour.expert_drawn: true
