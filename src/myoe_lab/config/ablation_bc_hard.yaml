# MYOE against Drm-BC and MBC with the same demo bootstrap, and MYOE with the paper's recipe, on
# two tasks plain BC does not solve from five demos (BC floor: handle-pull-v3 0.47,
# coffee-push-v3 0.48, docs/bc_floor.md). In-process, one core per cell:
#   ./myoe run myoe_lab ablation --config ablation_bc_hard.yaml --out docs/results/ablation-bc-hard
recipe: bootstrap
preset: cpu
tasks: [handle-pull-v3, coffee-push-v3]
seeds: [0, 1]
env_steps: 40000
eval_every: 2
pretrain_eval: 20
variants:
  myoe: {}
  drm_bc: {agent: dreamer_bc}
  mbc: {agent: mbc}
  myoe_paper: {recipe: paper}
  # the bootstrap's policy input before the change to obs: the latent and the observation
  myoe_latent_obs: {heads.policy_input: latent_obs}
  drm_bc_latent_obs: {agent: dreamer_bc, heads.policy_input: latent_obs}
  # the policy reads the observation alone (its reconstruction in imagination), not [h, s]
  myoe_obs: {heads.policy_input: obs}
  drm_bc_obs: {agent: dreamer_bc, heads.policy_input: obs}
  # and the policy's std fitted to the clone's miss (the mean's squared error leaves it at 0.89)
  myoe_obs_std: {heads.policy_input: obs, behaviour.expert_loss: mse_std}
  drm_bc_obs_std: {agent: dreamer_bc, heads.policy_input: obs, behaviour.expert_loss: mse_std}
  # four times the pretraining updates (300 -> 1200): the pretrained observation policy alone
  # reached 0.55-0.6 of handle-pull after 300 updates and 0.90 after 1200 (a pretrain-only probe)
  myoe_pre1200: {runtime.pretrain_updates: 1200}
  drm_bc_pre1200: {agent: dreamer_bc, runtime.pretrain_updates: 1200}
  mbc_pre1200: {agent: mbc, runtime.pretrain_updates: 1200}
  # a critic and reward head that fit returns of about -200 in a run's ~1,500 updates (issue 13):
  # the reference's two-hot symlog heads, and with its replay value loss (scale 0.3)
  myoe_twohot: {heads.value_loss: twohot, heads.reward_loss: twohot}
  myoe_twohot_repval: {heads.value_loss: twohot, heads.reward_loss: twohot,
                       behaviour.repval_scale: 0.3}
  drm_bc_twohot: {agent: dreamer_bc, heads.value_loss: twohot, heads.reward_loss: twohot}
  drm_bc_twohot_repval: {agent: dreamer_bc, heads.value_loss: twohot, heads.reward_loss: twohot,
                         behaviour.repval_scale: 0.3}
  # both: the 1200-update pretraining and a critic that can fit the returns
  myoe_pre1200_twohot_repval: {runtime.pretrain_updates: 1200, heads.value_loss: twohot,
                               heads.reward_loss: twohot, behaviour.repval_scale: 0.3}
  drm_bc_pre1200_twohot_repval: {agent: dreamer_bc, runtime.pretrain_updates: 1200,
                                 heads.value_loss: twohot, heads.reward_loss: twohot,
                                 behaviour.repval_scale: 0.3}
  # and the preference prior on its own GRU core (the reference's), not the action-conditioned
  # shared one, so r^p stops tracking r^o and the regret 2r^o - r^p no longer mostly cancels
  myoe_pre1200_twohot_repval_sep: {runtime.pretrain_updates: 1200, heads.value_loss: twohot,
                                   heads.reward_loss: twohot, behaviour.repval_scale: 0.3,
                                   ssm.preference_core: separate}
