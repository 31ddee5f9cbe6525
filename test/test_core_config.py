"""Agent configs: presets and agents as overlays, overrides, clear errors, a stable hash."""

import pytest

from myoe_agent.core.config import AGENTS, PRESETS, AgentConfig, config_hash, load_config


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


@pytest.mark.parametrize("kwargs, message", [
    ({"preset": "huge"}, "valid presets"),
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
