"""Which autocast dtype to train with on which device (runtime.autocast "auto", "bf16", "none").

bf16 autocast pays off only where the hardware runs bf16 natively. On a CPU with AMX or
AVX512-BF16 it is faster than fp32; on one without (AVX2 only) torch emulates it and the cpu
preset's update runs several times slower than in fp32. On CUDA, bf16 where the GPU supports it.
"auto" chooses accordingly; "bf16" and "none" are kept as set.
"""

from __future__ import annotations

import platform

import torch

AUTOCAST_CHOICES = ("auto", "bf16", "none")
_CPUINFO = "/proc/cpuinfo"


def _cpuinfo_value(key: str) -> str | None:
    """The first `key : value` line of /proc/cpuinfo, or None (no such file or line)."""
    try:
        with open(_CPUINFO) as f:
            for line in f:
                name, sep, value = line.partition(":")
                if sep and name.strip() == key:
                    return value.strip()
    except OSError:
        return None
    return None


def cpu_native_bf16() -> str | None:
    """The CPU feature that runs bf16 natively ("AMX" or "AVX512-BF16"), or None.

    Asks torch where it can tell (it also checks that the OS enables AMX), else reads the flags
    of /proc/cpuinfo."""
    amx = getattr(torch.cpu, "_is_amx_tile_supported", None)
    avx512 = getattr(torch.cpu, "_is_avx512_bf16_supported", None)
    if amx is not None or avx512 is not None:
        if amx is not None and amx():
            return "AMX"
        if avx512 is not None and avx512():
            return "AVX512-BF16"
        return None
    flags = set((_cpuinfo_value("flags") or "").split())
    if "amx_bf16" in flags:
        return "AMX"
    if "avx512_bf16" in flags:
        return "AVX512-BF16"
    return None


def _cuda_native_bf16(device: torch.device) -> bool:
    """torch.cuda.is_bf16_supported() on `device`, not counting emulated bf16."""
    with torch.cuda.device(device):
        try:
            return bool(torch.cuda.is_bf16_supported(including_emulation=False))
        except TypeError:  # a torch without the argument
            return bool(torch.cuda.is_bf16_supported())


def cpu_capability() -> str:
    """torch's CPU kernel capability ("AVX2", "AVX512", "DEFAULT", ...)."""
    try:
        return str(torch.backends.cpu.get_cpu_capability())
    except (AttributeError, RuntimeError):
        return "unknown"


def cpu_model() -> str:
    return _cpuinfo_value("model name") or platform.processor() or platform.machine() \
        or "unknown CPU"


def cpu_description() -> str:
    """The CPU model, torch's capability and whether bf16 is native, for benchmark headers."""
    native = cpu_native_bf16()
    return (f"{cpu_model()}, torch capability {cpu_capability()}, native bf16 "
            f"{f'yes ({native})' if native else 'no'}")


def resolve_autocast(setting: str, device: torch.device | str) -> tuple[str, str]:
    """The autocast to use ("bf16" or "none") for runtime.autocast `setting` on `device`, and
    a sentence saying why."""
    if setting not in AUTOCAST_CHOICES:
        raise ValueError(f"runtime.autocast is {setting!r}; valid values: "
                         f"{list(AUTOCAST_CHOICES)}")
    if setting == "bf16":
        return "bf16", "bf16, set explicitly (runtime.autocast bf16)"
    if setting == "none":
        return "none", "fp32, set explicitly (runtime.autocast none)"
    device = torch.device(device)
    if device.type == "cpu":
        native = cpu_native_bf16()
        if native:
            return "bf16", f"auto: bf16, the CPU runs bf16 natively ({native})"
        return "none", (f"auto: fp32, the CPU has no native bf16 (capability "
                        f"{cpu_capability()}, no AVX512-BF16/AMX): bf16 would be emulated")
    if device.type == "cuda":
        name = torch.cuda.get_device_name(device)
        if _cuda_native_bf16(device):
            return "bf16", f"auto: bf16, the GPU runs bf16 natively ({name})"
        return "none", f"auto: fp32, the GPU has no native bf16 ({name})"
    return "none", f"auto: fp32, no bf16 rule for device type {device.type!r}"
