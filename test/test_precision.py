"""runtime.autocast: "auto" picks bf16 only where the device runs it natively."""

import warnings

import pytest
import torch

from myoe_agent.core.conf.config import config_hash, load_config
from myoe_agent.core.model import precision
from myoe_agent.core.model.networks import norm_layer
from myoe_agent.core.model.precision import cpu_description, resolve_autocast
from myoe_agent.core.runtime.agent import Agent
from myoe_lab.synthetic import random_batch
from myoe_sim_bridge.envs.point_mass import PointMassEnv

CPU = torch.device("cpu")


def _cpu_detection(monkeypatch, amx: bool, avx512_bf16: bool) -> None:
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16,
                        raising=False)


def test_auto_is_fp32_on_a_cpu_without_native_bf16(monkeypatch):
    _cpu_detection(monkeypatch, amx=False, avx512_bf16=False)
    monkeypatch.setattr(torch.backends.cpu, "get_cpu_capability", lambda: "AVX2")
    chosen, reason = resolve_autocast("auto", CPU)
    assert chosen == "none"
    assert reason.startswith("auto: fp32") and "AVX2" in reason and "emulated" in reason
    assert "native bf16 no" in cpu_description()


@pytest.mark.parametrize("amx, avx512, feature", [(True, False, "AMX"),
                                                  (False, True, "AVX512-BF16"),
                                                  (True, True, "AMX")])
def test_auto_is_bf16_on_a_cpu_with_native_bf16(monkeypatch, amx, avx512, feature):
    _cpu_detection(monkeypatch, amx=amx, avx512_bf16=avx512)
    chosen, reason = resolve_autocast("auto", "cpu")
    assert chosen == "bf16"
    assert reason == f"auto: bf16, the CPU runs bf16 natively ({feature})"
    assert f"native bf16 yes ({feature})" in cpu_description()


@pytest.mark.parametrize("flags, expected", [("fpu avx2 amx_bf16 amx_tile", "bf16"),
                                             ("fpu avx2 avx512f avx512_bf16", "bf16"),
                                             ("fpu avx2 avx512f", "none")])
def test_without_torch_detection_the_cpuinfo_flags_decide(monkeypatch, tmp_path, flags,
                                                          expected):
    monkeypatch.delattr(torch.cpu, "_is_amx_tile_supported", raising=False)
    monkeypatch.delattr(torch.cpu, "_is_avx512_bf16_supported", raising=False)
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(f"processor\t: 0\nmodel name\t: Test CPU 9000\nflags\t\t: {flags}\n")
    monkeypatch.setattr(precision, "_CPUINFO", str(cpuinfo))
    assert resolve_autocast("auto", CPU)[0] == expected
    assert cpu_description().startswith("Test CPU 9000, torch capability ")


def test_without_cpuinfo_the_description_still_names_the_cpu(monkeypatch, tmp_path):
    monkeypatch.setattr(precision, "_CPUINFO", str(tmp_path / "missing"))
    assert cpu_description().split(",")[0]  # platform's name, never empty


@pytest.mark.parametrize("amx", [False, True])
@pytest.mark.parametrize("setting, reason", [("bf16", "bf16, set explicitly"),
                                             ("none", "fp32, set explicitly")])
def test_explicit_settings_pass_through(monkeypatch, amx, setting, reason):
    _cpu_detection(monkeypatch, amx=amx, avx512_bf16=False)
    chosen, why = resolve_autocast(setting, CPU)
    assert chosen == setting and why.startswith(reason)


def test_cuda_follows_bf16_support(monkeypatch):
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda device=None: "Test GPU")
    monkeypatch.setattr(torch.cuda, "device", lambda device: _Null())
    for supported, chosen in ((True, "bf16"), (False, "none")):
        monkeypatch.setattr(torch.cuda, "is_bf16_supported",
                            lambda including_emulation=True, s=supported: s)
        got, reason = resolve_autocast("auto", torch.device("cuda"))
        assert got == chosen and "Test GPU" in reason


class _Null:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_invalid_setting_is_refused_with_the_valid_values():
    with pytest.raises(ValueError, match=r"runtime.autocast is 'fp16'.*'auto', 'bf16', 'none'"):
        load_config("tiny", "myoe", {"runtime.autocast": "fp16"})
    with pytest.raises(ValueError, match="runtime.autocast"):
        resolve_autocast("fp16", CPU)


def test_defaults_and_hash_keep_the_setting_as_given():
    assert load_config("cpu").runtime.autocast == "auto"
    assert load_config("tiny").runtime.autocast == "none"
    auto = load_config("cpu")
    assert config_hash(auto) == config_hash(load_config("cpu", "myoe",
                                                        {"runtime.autocast": "auto"}))
    assert config_hash(auto) != config_hash(load_config("cpu", "myoe",
                                                        {"runtime.autocast": "bf16"}))


@pytest.mark.parametrize("native", [False, True])
def test_agent_resolves_auto_once_and_trains(monkeypatch, tmp_path, native):
    _cpu_detection(monkeypatch, amx=native, avx512_bf16=False)
    spec = PointMassEnv().spec
    agent = Agent(load_config("tiny", "myoe", {"runtime.autocast": "auto"}), spec)
    assert agent.autocast == ("bf16" if native else "none")
    assert agent.autocast_reason.startswith("auto: " + ("bf16" if native else "fp32"))
    assert agent.config.runtime.autocast == "auto"  # the config keeps what was asked
    with agent._autocast(True):
        assert torch.is_autocast_enabled("cpu") == native
    metrics = agent.train(random_batch(spec, 2, 8))
    assert metrics["skipped"] == 0.0
    path = tmp_path / "agent.ckpt"
    agent.save_checkpoint(path)
    resumed = Agent.load_checkpoint(path, spec)
    assert (resumed.autocast, resumed.autocast_reason) == (agent.autocast, agent.autocast_reason)
    assert resumed.config_hash == agent.config_hash


def _norm_inputs(size=96):
    torch.manual_seed(0)
    return torch.nn.Linear(48, size), torch.randn(6, 5, 48)


@pytest.mark.parametrize("name", ["rms", "layer"])
def test_norm_in_fp32_is_torchs_own_bit_for_bit(name):
    lin, x = _norm_inputs()
    norm = norm_layer(name, 96)
    with torch.no_grad():
        norm.weight.uniform_(0.5, 1.5)
    reference = (torch.nn.RMSNorm(96, eps=1e-4) if name == "rms"
                 else torch.nn.LayerNorm(96, eps=1e-3))
    reference.load_state_dict(norm.state_dict())
    grads = []
    for module in (norm, reference):
        lin.zero_grad()
        module.zero_grad()
        y = module(lin(x))
        (y * torch.arange(96.0)).sum().backward()
        grads.append((y.detach(), lin.weight.grad.clone(), module.weight.grad.clone()))
    for ours, theirs in zip(*grads):
        assert torch.equal(ours, theirs)


@pytest.mark.parametrize("name", ["rms", "layer"])
def test_norm_under_cpu_bf16_autocast_is_fused_finite_and_close(name):
    lin, x = _norm_inputs()
    norm = norm_layer(name, 96)
    target = norm(lin(x)).detach()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "Mismatch dtype ... Cannot dispatch to fused"
        with torch.autocast("cpu", dtype=torch.bfloat16):
            y = norm(lin(x))
    assert y.dtype == torch.bfloat16
    assert torch.isfinite(y).all()
    torch.testing.assert_close(y.float(), target, atol=0.05, rtol=0.02)
    y.float().sum().backward()
    assert norm.weight.grad.dtype == torch.float32
    assert torch.isfinite(norm.weight.grad).all() and torch.isfinite(lin.weight.grad).all()
