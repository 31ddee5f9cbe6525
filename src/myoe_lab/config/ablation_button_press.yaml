# The demo bootstrap's parts, added one at a time on the paper's recipe, on button-press-v3.
#   ./myoe run myoe_lab ablation --config ablation_button_press.yaml --out docs/results/ablation-button-press
recipe: paper
preset: cpu
tasks: [button-press-v3]
seeds: [0]
env_steps: 20000
eval_every: 2                 # one evaluation episode every 2 training episodes
pretrain_eval: 20             # evaluation episodes right after pretraining
variants:
  paper: {}
  pretrain: {runtime.pretrain_updates: 300}
  demo_mix: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25}
  bc_mask: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25,
            behaviour.expert_norm: mask}
  bc_mean: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25,
            behaviour.expert_norm: mask, behaviour.expert_sample: false}
  policy_obs: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25,
               behaviour.expert_norm: mask, behaviour.expert_sample: false,
               heads.policy_input: latent_obs}
  joint: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25,
          behaviour.expert_norm: mask, behaviour.expert_sample: false,
          heads.policy_input: latent_obs, runtime.positive_update: joint}
  warmup: {runtime.pretrain_updates: 300, runtime.demo_fraction: 0.25,
           behaviour.expert_norm: mask, behaviour.expert_sample: false,
           heads.policy_input: latent_obs, runtime.positive_update: joint,
           runtime.policy_warmup: 200}
