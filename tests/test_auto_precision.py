"""`hidden_precision: auto` and the compute policy built from `compute=fast|exact`: the hardware checks decide, a
run records what it chose, the policy reaches every network, and the explicit values still give the exact path."""

from __future__ import annotations

import shutil

import pytest
import torch
from omegaconf import OmegaConf

import ncsdf.compute as compute_module
from ncsdf.compute import EXACT, ComputePolicy, resolve_config, resolve_precision
from ncsdf.kernels.softplus import FusedSoftplus
from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.hybrid import HybridGeometry
from ncsdf.models.mlp import MLP, SDFMLP
from ncsdf.utils import hardware


def small_hybrid() -> HybridGeometry:
    return HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8)


def networks(module: torch.nn.Module) -> list[torch.nn.Module]:
    """Every MLP and SDF MLP inside `module` (the networks that read a compute policy)."""
    return [m for m in module.modules() if isinstance(m, (MLP, SDFMLP))]


@pytest.mark.parametrize("device, native, expected", [
    ("cuda", True, "bf16"), ("cuda", False, "fp32"), ("cpu", True, "fp32"), ("cpu", False, "fp32"),
])
def test_auto_precision_is_bf16_only_on_a_gpu_with_native_bf16(monkeypatch, device, native, expected):
    monkeypatch.setattr(compute_module, "native_bf16", lambda device_type=None: native)
    assert resolve_precision("auto", device) == expected
    # explicit values stay
    assert resolve_precision("fp32", device) == "fp32" and resolve_precision("bf16", device) == "bf16"
    assert ComputePolicy.build("fast", "auto", device).hidden_precision == expected
    assert ComputePolicy.build("exact", "auto", device).hidden_precision == expected


def test_auto_precision_without_a_device_asks_where_training_runs(monkeypatch):
    monkeypatch.setattr(compute_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(compute_module, "kernel_compiler", lambda device_type=None: False)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_precision("auto") == "fp32"  # a CPU with native bf16 still runs fp32 (docs/performance.md)
    geometry = ComputePolicy.build("fast", "auto").apply(MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=4,
                                                                      skip_layers=()))
    assert geometry.mlp.compute.hidden_precision == "fp32" and not geometry.mlp.compute.mixed
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_precision("auto") == "bf16"
    geometry = ComputePolicy.build("fast", "auto").apply(MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=4,
                                                                      skip_layers=()))
    assert geometry.mlp.compute.hidden_precision == "bf16" and geometry.mlp.compute.mixed


@pytest.mark.parametrize("precision, compiler, fused", [
    ("bf16", True, True), ("bf16", False, False), ("fp32", True, False), ("fp32", False, False),
])
def test_fast_fuses_the_softplus_only_with_bf16_and_a_compiler(monkeypatch, precision, compiler, fused):
    monkeypatch.setattr(compute_module, "kernel_compiler", lambda device_type=None: compiler)
    fast = ComputePolicy.build("fast", precision)
    assert fast == ComputePolicy(hidden_precision=precision, fused_softplus=fused, mixed_features=precision == "bf16",
                                 fused_adam=True)
    # exact: none of the faster paths, only the precision asked for
    assert ComputePolicy.build("exact", precision) == ComputePolicy(hidden_precision=precision)
    assert ComputePolicy.build("exact", "fp32") == EXACT == ComputePolicy()


def test_the_policy_reaches_every_network_and_every_softplus_of_a_geometry(monkeypatch):
    monkeypatch.setattr(compute_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(compute_module, "kernel_compiler", lambda device_type=None: True)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)  # where auto picks bf16
    fast = ComputePolicy.build("fast", "auto")
    plain = small_hybrid()
    geometry = small_hybrid()
    geometry.load_state_dict(plain.state_dict())
    assert fast.apply(geometry) is geometry
    assert len(networks(geometry)) >= 2 and all(net.compute is fast for net in networks(geometry))
    activations = [m for m in geometry.modules() if isinstance(m, (FusedSoftplus, torch.nn.Softplus))]
    assert activations and all(isinstance(m, FusedSoftplus) for m in activations)
    assert all(m.beta == geometry.smooth.mlp.activation.beta for m in activations)
    # the swap adds and drops no parameter: the state dict is the plain model's
    assert {k: v.shape for k, v in geometry.state_dict().items()} == {k: v.shape for k, v in plain.state_dict().items()}
    assert all(net.compute is EXACT for net in networks(plain))  # the class default: the plain computation

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # a CPU, even with native bf16: fp32
    cpu = ComputePolicy.build("fast", "auto").apply(small_hybrid())
    assert not any(isinstance(m, FusedSoftplus) for m in cpu.modules())  # fp32: nn.Softplus
    assert all(net.compute.hidden_precision == "fp32" for net in networks(cpu))
    exact = ComputePolicy.build("exact", "bf16").apply(small_hybrid())  # bf16 layers, but nothing fused
    assert not any(isinstance(m, FusedSoftplus) for m in exact.modules())
    assert all(net.compute.mixed and not net.compute.mixed_features for net in networks(exact))


def test_misspelt_values_are_rejected():
    with pytest.raises(ValueError, match="hidden_precision must be one of"):
        resolve_precision("bf-16")
    with pytest.raises(ValueError, match="compute must be one of"):
        ComputePolicy.build("quick", "fp32")
    with pytest.raises(ValueError, match="must be 'fp32' or 'bf16'"):
        ComputePolicy(hidden_precision="auto")  # a policy holds a resolved precision


def test_resolve_config_writes_the_choice_into_the_config(monkeypatch):
    monkeypatch.setattr(compute_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    config = {"hidden_precision": "auto", "system": {"p": "${hidden_precision}"},
              "compute": {"mode": "fast", "hidden_precision": "${hidden_precision}"}}
    cfg = OmegaConf.create({**config, "trainer": {"accelerator": "auto"}})
    OmegaConf.set_struct(cfg, True)
    resolve_config(cfg)
    assert cfg.hidden_precision == "bf16" and cfg.system.p == "bf16" and cfg.compute.hidden_precision == "bf16"
    cpu = OmegaConf.create({**config, "trainer": {"accelerator": "cpu"}})
    resolve_config(cpu)  # accelerator=cpu asks about the CPU even where a GPU is visible
    assert cpu.hidden_precision == "fp32" and cpu.system.p == "fp32" and cpu.compute.hidden_precision == "fp32"
    explicit = OmegaConf.create({"hidden_precision": "bf16", "trainer": {"accelerator": "cpu"}})
    resolve_config(explicit)
    assert explicit.hidden_precision == "bf16"
    with pytest.raises(ValueError, match="hidden_precision must be one of"):
        resolve_config(OmegaConf.create({"hidden_precision": "half"}))


def test_kernel_compiler_is_false_without_a_cpp_compiler():
    import torch._inductor.config as inductor_config

    hardware.kernel_compiler.cache_clear()
    try:
        with inductor_config.patch({"cpp.cxx": ("no-such-compiler-ncsdf",)}):
            assert hardware.kernel_compiler("cpu") is False
        hardware.kernel_compiler.cache_clear()
        if shutil.which("g++") or shutil.which("c++"):
            assert hardware.kernel_compiler("cpu") is True
    finally:
        hardware.kernel_compiler.cache_clear()


def test_native_bf16_reads_the_cpu_capabilities(monkeypatch):
    hardware.native_bf16.cache_clear()
    try:
        monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: {"amx_bf16": False, "avx512_bf16": False})
        assert hardware.native_bf16("cpu") is False
        hardware.native_bf16.cache_clear()
        monkeypatch.setattr(torch.cpu, "get_capabilities", lambda: {"amx_bf16": False, "avx512_bf16": True})
        assert hardware.native_bf16("cpu") is True
    finally:
        hardware.native_bf16.cache_clear()
