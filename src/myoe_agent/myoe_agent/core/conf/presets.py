"""The named agent configurations: presets (model sizes, batch, rates), recipes (how an agent
starts from its demos) and agents (which parts of the method are on), each a small overlay of
nested dicts on the dataclass defaults of `core/conf/config.py`, which applies them in that order
(`load_config`) and checks the result."""

from __future__ import annotations

from typing import Any

# CPU presets take the posterior out of the recurrence ("absolute", DreamerV3's and the
# reference's option) so the GRU runs as one native call per sequence: several times faster
# on CPU than stepping the paper's filtering posterior in Python. paper_12m keeps the paper's.
_FAST_SSM = {"posterior": "absolute", "core": "torch_gru"}

PRESETS: dict[str, dict[str, Any]] = {
    # Unit tests (seconds), and small enough to learn the point mass in a minute or two.
    "tiny": {
        "encoder": {"mlp_units": 64, "mlp_layers": 1, "cnn_depth": 4},
        "query": {"learnable_dim": 8, "units": 16, "cnn_depth": 4},
        "ssm": {**_FAST_SSM, "deter": 64, "hidden": 64, "stoch": 8, "classes": 8},
        "heads": {"units": 64, "layers": 1, "decoder_units": 64, "decoder_layers": 1},
        "behaviour": {"discount": 0.99},
        "bc": {"units": 64, "layers": 1, "latent": 4},
        # the PPO baselines' MLPs sized to MYOE's parameter count at each preset (as the paper
        # constrains every agent to about the same size); parameter_counts() compares them
        "ppo": {"units": 200},
        "ail": {"units": 64},
        "optim": {"lr": 1e-3},
        "runtime": {"batch_size": 8, "sequence_length": 16, "autocast": "none"},
    },
    # The default: state observations, learns a Meta-World task in minutes on 2 cores.
    "cpu": {
        "encoder": {"mlp_units": 128},
        "ssm": {**_FAST_SSM, "deter": 128, "hidden": 128, "stoch": 8, "classes": 8},
        "heads": {"units": 128, "decoder_units": 128},
        "behaviour": {"imag_starts": 64, "discount": 0.99},
        "ppo": {"units": 384},
        "ail": {"units": 128},
    },
    # 64x64 camera, small, for a CPU smoke run.
    "pixels_cpu": {
        "encoder": {"mlp_units": 128, "cnn_depth": 16, "cnn_mults": (1, 2, 3, 4)},
        "ssm": {**_FAST_SSM, "deter": 128, "hidden": 128, "stoch": 8, "classes": 8},
        "heads": {"units": 128, "decoder_units": 128},
        "behaviour": {"imag_starts": 64, "discount": 0.99},
        "ppo": {"units": 288},
        "ail": {"units": 128},
    },
    # The paper's ~12M-parameter pixel model (reference "12m": deter 2048, hidden 256,
    # 16x16 latents, 8 GRU blocks), the paper's filtering posterior and the reference's
    # optimiser; a GPU job.
    "paper_12m": {
        "encoder": {"mlp_units": 256, "mlp_layers": 3, "cnn_depth": 32, "cnn_mults": (2, 3, 4, 4),
                    "norm": "rms"},
        "query": {"learnable_dim": 256, "units": 256},
        "ssm": {"deter": 2048, "hidden": 256, "blocks": 8, "stoch": 16, "classes": 16,
                "norm": "rms"},
        "heads": {"units": 256, "layers": 1, "decoder_units": 256, "decoder_layers": 3,
                  "norm": "rms"},
        "ppo": {"units": 1152, "layers": 3},
        "optim": {"lr": 6e-5, "clip": "agc", "clip_value": 0.3, "warmup": 1000, "eps": 1e-20},
        "runtime": {"batch_size": 16, "sequence_length": 64},
    },
}

# How an agent uses its five demos. "paper": as the paper and the reference (random first
# episodes, the expert term averaged over the whole batch, the policy on the latent state).
# "bootstrap": beyond the paper, measured on Meta-World button-press (docs/results.md, the
# ablation): MoDem's recipe of pretraining on the demos before the first episode and demo
# sequences in every main batch, the expert term averaged over its own rows (as MBC's) on the
# policy mean, and a policy that reads the observation it acts on, not the latent (the cpu
# preset's 8x8 categorical latent alone cloned button-press in 0.45 of episodes after 600
# pretraining updates where an MLP on the state clones it in all; latent + observation cloned
# button-press but not handle-pull, 0.00 after 300 updates against 0.55 for the observation
# alone, whose 40,000-step run ended at 0.65 against 0.20: docs/results.md).
RECIPES: dict[str, dict[str, Any]] = {
    "paper": {},
    "bootstrap": {
        # one optimiser step on the main and positive batches stacked: the same success at
        # 20,000 steps in-process, ~1.3x the updates per second
        "runtime": {"pretrain_updates": 300, "demo_fraction": 0.25, "positive_update": "joint"},
        "behaviour": {"expert_norm": "mask", "expert_sample": False},
        "heads": {"policy_input": "obs"},
    },
}
# "selfimit", the default: "bootstrap", and the expert term (eq. 13c) also clones the agent's
# own successful episodes (rho > 0), as MBC clones them, fitted to the actions as the policy
# drew them before the clip to [-1, 1] (a mean fitted to the clipped ones shrinks towards 0
# and collapsed handle-pull). Measured at 100,000 env steps, 2 seeds, on the six BC-hard
# Meta-World rows (docs/results.md, the 100k table): 0.2 above the BC floor on 4 and at or
# above MBC on 4, where the paper's mask under "bootstrap" was below MBC on both rows it ran.
RECIPES["selfimit"] = {
    **RECIPES["bootstrap"],
    "behaviour": {**RECIPES["bootstrap"]["behaviour"], "expert_mask": "positive",
                  "expert_drawn": True},
}
DEFAULT_RECIPE = "selfimit"

AGENTS: dict[str, dict[str, Any]] = {
    "myoe": {},
    # The regret-off ablation: MYOE with only the regret term of eq. 9 removed (R = r^o +
    # alpha H); the preference branch is still trained (eq. 4e-4f, 6) and still read by the
    # expert mask and, where the config says so, by the policy.
    "myoe_noregret": {"behaviour": {"regret_scale": 0.0}},
    # Drm-BC: no preference branch; intrinsic reward is reward plus state entropy.
    "dreamer_bc": {
        "ssm": {"preference": False},
        "wm_loss": {"prefdyn": 0.0, "prefrep": 0.0, "dist": 0.0, "mixture": 0.0},
        "behaviour": {"regret_scale": 0.0},
    },
    "mbc": {"bc": {"kind": "mlp"}},
    "mbc_rnn": {"bc": {"kind": "rnn"}},
    "mbc_vae": {"bc": {"kind": "vae"}},
    # PPO-BC: PPO on the replayed sparse reward plus behaviour cloning of expert actions.
    "ppo_bc": {},
    # LAIfO: PPO on a discriminator reward over (x_t, x_{t+1}); never sees expert actions.
    # (no pretraining: its losses on demo-only batches have no agent class to learn from)
    "laifo": {"ppo": {"bc_scale": 0.0, "rl_on_expert": False},
              "runtime": {"pretrain_updates": 0}},
}
