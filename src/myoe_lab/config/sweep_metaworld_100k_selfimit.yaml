# Issue 13, a variant of sweep_metaworld_100k.yaml: MYOE whose expert term (eq. 13c) also
# clones the steps of its own successful episodes (behaviour.expert_mask: positive), as MBC
# clones them, with every other setting of the 100k table. The question it answers: does
# MYOE fall behind MBC at 100k because, with the paper's mask, it learns from its own
# successes only through the imagined advantage? (MBC is in sweep_metaworld_100k.yaml: it
# always clones its own successes, so its cells there are its cells here.)
#   ./myoe run myoe_lab sweep --config sweep_metaworld_100k_selfimit.yaml --root docs/results
base: sweep_metaworld_100k.yaml  # its tasks, seeds and protocol; what follows replaces or adds
name: metaworld-100k-selfimit
agents: [myoe, dreamer_bc]  # Drm-BC with the same mask: what the preference regret adds
protocol:
  config_overrides:
    behaviour.expert_mask: positive  # the expert term also clones the agent's own successes (rho > 0), as MBC
