"""Agent configs: presets and agents as overlays, overrides, clear errors, a stable hash."""

import pytest

from myoe_agent.core.conf.config import (
    AGENTS,
    PRESETS,
    RECIPES,
    AgentConfig,
    config_hash,
    load_config,
)
from myoe_agent.core.conf.presets import DEFAULT_RECIPE


@pytest.mark.parametrize("preset", sorted(PRESETS))
@pytest.mark.parametrize("agent", sorted(AGENTS))
def test_every_preset_and_agent_loads(preset, agent):
    config = load_config(preset, agent)
    assert config.preset == preset and config.agent == agent
    assert AgentConfig.from_dict(config.to_dict()) == config


def test_defaults_follow_the_paper_where_it_gives_a_number():
    c = load_config("cpu")
    assert c.behaviour.regret_scale == 1.0 and c.behaviour.expert_scale == 0.5
    assert c.behaviour.actor_entropy == pytest.approx(3e-4)
    assert c.behaviour.state_entropy_scale == pytest.approx(3e-4)
    assert c.wm_loss.mixture_alpha == pytest.approx(0.1)
    assert c.ssm.preference and c.ssm.mixture == 2


def test_baselines_switch_parts_off():
    drm = load_config("cpu", "dreamer_bc")
    assert not drm.ssm.preference and drm.behaviour.regret_scale == 0.0
    assert load_config("cpu", "mbc_rnn").bc.kind == "rnn" and load_config("cpu", "mbc").is_bc


def test_overrides_dotted_and_nested():
    c = load_config("tiny", overrides={"ssm.deter": 48, "optim": {"lr": 0.01}})
    assert c.ssm.deter == 48 and c.optim.lr == 0.01
    assert c.ssm.hidden == load_config("tiny").ssm.hidden


def differing_fields(a: AgentConfig, b: AgentConfig) -> set[str]:
    """The dotted config fields whose values differ between two configs."""
    da, db = a.to_dict(), b.to_dict()
    return {f"{k}.{f}" for k, v in da.items() if isinstance(v, dict) for f in v
            if v[f] != db[k][f]}


def test_the_paper_recipe_keeps_the_papers_settings_and_bootstrap_only_what_it_names():
    paper = load_config("cpu", recipe="paper")
    assert paper.recipe == "paper" and paper.runtime.pretrain_updates == 0
    assert paper.runtime.demo_fraction == 0.0 and paper.runtime.positive_update == "separate"
    assert paper.behaviour.expert_norm == "batch" and paper.behaviour.expert_sample
    assert paper.heads.policy_input == "latent" and paper.runtime.policy_warmup == 0
    boot = load_config("cpu", recipe="bootstrap")
    assert boot.recipe == "bootstrap" and boot.runtime.pretrain_updates > 0
    assert 0.0 < boot.runtime.demo_fraction < 1.0 and boot.heads.policy_input == "obs"
    assert boot.behaviour.expert_norm == "mask" and not boot.behaviour.expert_sample
    # only what RECIPES names differs between the two
    differ = differing_fields(boot, paper)
    named = {f"{k}.{f}" for k, v in RECIPES["bootstrap"].items() for f in v}
    assert differ == named
    assert load_config("cpu", "laifo").runtime.pretrain_updates == 0  # nothing to pretrain
    assert config_hash(paper) != config_hash(boot)


def test_selfimit_is_the_default_and_is_bootstrap_plus_cloning_its_own_draws():
    boot, own = load_config("cpu", recipe="bootstrap"), load_config("cpu")
    assert own.recipe == "selfimit" and DEFAULT_RECIPE == "selfimit"
    assert own.behaviour.expert_mask == "positive" and own.behaviour.expert_drawn
    assert boot.behaviour.expert_mask == "expert" and not boot.behaviour.expert_drawn
    assert differing_fields(own, boot) == {"behaviour.expert_mask", "behaviour.expert_drawn"}
    assert RECIPES["bootstrap"]["behaviour"] == {"expert_norm": "mask", "expert_sample": False}
    for agent in ("dreamer_bc", "mbc", "ppo_bc"):  # every agent takes it; MBC's BC ignores it
        assert load_config("cpu", agent).recipe == "selfimit"


@pytest.mark.parametrize("kwargs, message", [
    ({"preset": "huge"}, "valid presets"),
    ({"recipe": "modem"}, "valid recipes"),
    ({"overrides": {"runtime.demo_fraction": 1.0}}, "demo_fraction"),
    ({"overrides": {"heads.policy_input": "pixels"}}, "valid values"),
    ({"agent": "ppo"}, "valid agents"),
    ({"overrides": {"ssm.deterr": 3}}, "unknown config keys"),
    ({"overrides": {"ssm.deter": "big"}}, "needs a int"),
    ({"overrides": {"wm_loss.distance": "kl"}}, "valid values"),
    ({"overrides": {"ssm.deter": 100, "ssm.blocks": 8, "ssm.core": "dreamer"}}, "divisible"),
    ({"overrides": {"behaviour.lam": 1.5}}, "lam"),
])
def test_bad_configs_are_refused_with_a_clear_message(kwargs, message):
    with pytest.raises(ValueError, match=message):
        load_config(**kwargs)


def test_config_hash_is_stable_and_sensitive():
    assert config_hash(load_config("cpu")) == config_hash(load_config("cpu"))
    assert config_hash(load_config("cpu")) != config_hash(
        load_config("cpu", overrides={"optim.lr": 1e-3}))
    assert len(config_hash(load_config("cpu"))) == 16
