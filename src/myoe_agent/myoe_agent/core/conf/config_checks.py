"""What a valid agent config is: the choices of each option and the settings that must go
together (AgentConfig checks itself with `validate` when it is made)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from myoe_agent.core.conf.presets import AGENTS, RECIPES

if TYPE_CHECKING:
    from myoe_agent.core.conf.config import AgentConfig

NORMS = ("layer", "rms", "none")
POLICY_INPUTS = ("latent", "latent_obs", "obs", "obs_pref")
REGRET_FORMS = ("reward", "latent")
ACTS = ("silu", "elu", "relu", "gelu", "tanh")


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"config {name} is {value!r}; valid values: {list(choices)}")


def validate(c: AgentConfig) -> None:
    """ValueError naming the setting when a config's values do not go together."""
    _check_choice("agent", c.agent, tuple(AGENTS))
    _check_choice("recipe", c.recipe, tuple(RECIPES))
    for section in (c.encoder, c.ssm, c.heads):
        _check_choice("norm", section.norm, NORMS)
        _check_choice("act", section.act, ACTS)
    _check_choice("ssm.latent", c.ssm.latent, ("discrete", "gaussian"))
    _check_choice("ssm.preference_core", c.ssm.preference_core, ("shared", "separate"))
    _check_choice("ssm.core", c.ssm.core, ("dreamer", "torch_gru"))
    _check_choice("ssm.posterior", c.ssm.posterior, ("filter", "absolute"))
    if c.ssm.core == "torch_gru" and c.ssm.blocks != 1:
        raise ValueError("ssm.core 'torch_gru' has no blocks; set ssm.blocks to 1")
    _check_choice("heads.reward_loss", c.heads.reward_loss, ("mse", "symlog_mse", "twohot"))
    _validate_critic(c)
    _check_choice("heads.policy_input", c.heads.policy_input, POLICY_INPUTS)
    _check_choice("wm_loss.distance", c.wm_loss.distance, ("mse", "neg_cosine", "l1"))
    _check_choice("wm_loss.distance_form", c.wm_loss.distance_form, ("paper", "reference"))
    _check_choice("wm_loss.mixture_l2", c.wm_loss.mixture_l2, ("sample", "logits"))
    _check_choice("behaviour.regret_form", c.behaviour.regret_form, REGRET_FORMS)
    if c.heads.policy_input == "obs_pref" and not c.ssm.preference:
        raise ValueError("heads.policy_input 'obs_pref' reads the preference state s^p; the "
                         "agent has no preference branch (ssm.preference false)")
    _check_choice("behaviour.expert_mask", c.behaviour.expert_mask, ("expert", "positive"))
    _check_choice("behaviour.expert_norm", c.behaviour.expert_norm, ("batch", "mask"))
    _check_choice("behaviour.expert_loss", c.behaviour.expert_loss, ("mse", "nll", "mse_std"))
    if c.behaviour.expert_clip and c.behaviour.expert_drawn:
        hint = (f" (the recipe {c.recipe!r} has expert_drawn on: add behaviour.expert_drawn: "
                "false to use expert_clip)"
                if RECIPES[c.recipe].get("behaviour", {}).get("expert_drawn") else "")
        raise ValueError("behaviour.expert_clip and behaviour.expert_drawn correct the same "
                         "clip of the agent's own actions two ways; choose one" + hint)
    if c.behaviour.expert_clip and c.behaviour.expert_loss != "mse":
        raise ValueError("behaviour.expert_clip applies to expert_loss mse only, got "
                         f"{c.behaviour.expert_loss!r}")
    if c.runtime.policy_warmup < 0:
        raise ValueError(f"runtime.policy_warmup must be >= 0, got {c.runtime.policy_warmup}")
    if c.runtime.pretrain_updates < 0 or not 0.0 <= c.runtime.demo_fraction < 1.0:
        raise ValueError(f"runtime.pretrain_updates must be >= 0 and runtime.demo_fraction lie "
                         f"in [0, 1), got {c.runtime.pretrain_updates} and "
                         f"{c.runtime.demo_fraction}")
    _check_choice("bc.kind", c.bc.kind, ("mlp", "rnn", "vae"))
    _check_choice("ail.disc_input", c.ail.disc_input, ("auto", "vector", "latent"))
    if not 0.0 < c.ppo.clip < 1.0 or c.ppo.snapshot_every < 1:
        raise ValueError(f"ppo.clip must lie in (0, 1) and ppo.snapshot_every be positive, got "
                         f"{c.ppo.clip} and {c.ppo.snapshot_every}")
    _check_choice("optim.clip", c.optim.clip, ("agc", "norm", "none"))
    _check_choice("runtime.autocast", c.runtime.autocast, ("auto", "bf16", "none"))
    _check_choice("runtime.positive_update", c.runtime.positive_update, ("separate", "joint"))
    positive = {"ssm.deter": c.ssm.deter, "ssm.hidden": c.ssm.hidden, "ssm.stoch": c.ssm.stoch,
                "ssm.classes": c.ssm.classes, "ssm.mixture": c.ssm.mixture,
                "ssm.blocks": c.ssm.blocks, "behaviour.horizon": c.behaviour.horizon,
                "runtime.batch_size": c.runtime.batch_size,
                "runtime.sequence_length": c.runtime.sequence_length,
                "encoder.mlp_units": c.encoder.mlp_units, "heads.units": c.heads.units,
                "ppo.units": c.ppo.units, "ail.units": c.ail.units}
    for name, value in positive.items():
        if value <= 0:
            raise ValueError(f"config {name} must be positive, got {value}")
    if c.ssm.deter % c.ssm.blocks:
        raise ValueError(f"ssm.deter ({c.ssm.deter}) must be divisible by ssm.blocks "
                         f"({c.ssm.blocks})")
    if not 0.0 <= c.behaviour.lam <= 1.0 or not 0.0 <= c.behaviour.discount <= 1.0:
        raise ValueError("behaviour.lam and behaviour.discount must lie in [0, 1]")
    if not 0.0 <= c.ssm.unimix < 1.0:
        raise ValueError(f"ssm.unimix must lie in [0, 1), got {c.ssm.unimix}")
    if c.optim.lr <= 0:
        raise ValueError(f"optim.lr must be positive, got {c.optim.lr}")


def _validate_critic(c: AgentConfig) -> None:
    """The reward and value heads' kinds and bins, and the replay value loss's scale."""
    _check_choice("heads.value_loss", c.heads.value_loss, ("mse", "twohot"))
    if c.heads.twohot_bins < 2 or not c.heads.twohot_limit > 0:
        raise ValueError(f"heads.twohot_bins must be >= 2 and heads.twohot_limit positive, got "
                         f"{c.heads.twohot_bins} and {c.heads.twohot_limit}")
    if c.behaviour.repval_scale < 0:
        raise ValueError(f"behaviour.repval_scale must be >= 0, got {c.behaviour.repval_scale}")
