"""`hidden_precision: auto` and `softplus: auto`: the hardware checks decide, a run records what it chose,
and the explicit values still give the exact path."""

from __future__ import annotations

import shutil

import pytest
import torch
from omegaconf import OmegaConf

import ncsdf.models.mlp as mlp_module
import ncsdf.models.softplus as softplus_module
from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.hybrid import HybridGeometry
from ncsdf.models.mlp import check_precision
from ncsdf.models.softplus import FusedSoftplus, resolve_softplus
from ncsdf.train import resolve_auto_choices
from ncsdf.utils import hardware


@pytest.mark.parametrize("device, native, expected", [
    ("cuda", True, "bf16"), ("cuda", False, "fp32"), ("cpu", True, "fp32"), ("cpu", False, "fp32"),
])
def test_auto_precision_is_bf16_only_on_a_gpu_with_native_bf16(monkeypatch, device, native, expected):
    monkeypatch.setattr(mlp_module, "native_bf16", lambda device_type=None: native)
    assert check_precision("auto", device) == expected
    assert check_precision("fp32", device) == "fp32" and check_precision("bf16", device) == "bf16"  # explicit values stay


def test_auto_precision_without_a_device_asks_where_training_runs(monkeypatch):
    monkeypatch.setattr(mlp_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert check_precision("auto") == "fp32"  # a CPU with native bf16 still runs fp32 (docs/method.md)
    assert MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=4, skip_layers=(),
                       hidden_precision="auto").mlp.hidden_precision == "fp32"
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert check_precision("auto") == "bf16"


@pytest.mark.parametrize("precision, compiler, expected", [
    ("bf16", True, "fused"), ("bf16", False, "native"), ("fp32", True, "native"), ("fp32", False, "native"),
])
def test_auto_softplus_is_fused_only_with_bf16_and_a_compiler(monkeypatch, precision, compiler, expected):
    monkeypatch.setattr(softplus_module, "kernel_compiler", lambda device_type=None: compiler)
    assert resolve_softplus("auto", precision) == expected
    assert resolve_softplus("native", precision) == "native" and resolve_softplus("fused", precision) == "fused"


def test_auto_reaches_every_softplus_of_a_geometry(monkeypatch):
    monkeypatch.setattr(mlp_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(softplus_module, "kernel_compiler", lambda device_type=None: True)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)  # where auto picks bf16
    geometry = HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8,
                              hidden_precision="auto", softplus_impl="auto")
    activations = [m for m in geometry.modules() if isinstance(m, (FusedSoftplus, torch.nn.Softplus))]
    assert activations and all(isinstance(m, FusedSoftplus) for m in activations)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)  # a CPU, even with native bf16: fp32
    geometry = HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8,
                              hidden_precision="auto", softplus_impl="auto")
    assert not any(isinstance(m, FusedSoftplus) for m in geometry.modules())  # fp32: native Softplus


def test_misspelt_values_are_rejected():
    with pytest.raises(ValueError, match="hidden_precision must be one of"):
        check_precision("bf-16")
    with pytest.raises(ValueError, match="softplus must be one of"):
        resolve_softplus("fast", "bf16")


def test_resolve_auto_choices_writes_the_choice_into_the_config(monkeypatch):
    monkeypatch.setattr(mlp_module, "native_bf16", lambda device_type=None: True)
    monkeypatch.setattr(softplus_module, "kernel_compiler", lambda device_type=None: True)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    config = {"hidden_precision": "auto", "softplus": "auto", "system": {"p": "${hidden_precision}"}}
    cfg = OmegaConf.create({**config, "trainer": {"accelerator": "auto"}})
    OmegaConf.set_struct(cfg, True)
    resolve_auto_choices(cfg)
    assert cfg.hidden_precision == "bf16" and cfg.softplus == "fused" and cfg.system.p == "bf16"
    cpu = OmegaConf.create({**config, "trainer": {"accelerator": "cpu"}})
    resolve_auto_choices(cpu)  # accelerator=cpu asks about the CPU even where a GPU is visible
    assert cpu.hidden_precision == "fp32" and cpu.softplus == "native" and cpu.system.p == "fp32"
    exact = OmegaConf.create({"hidden_precision": "fp32", "softplus": "native", "trainer": {"accelerator": "auto"}})
    resolve_auto_choices(exact)
    assert exact.hidden_precision == "fp32" and exact.softplus == "native"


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
