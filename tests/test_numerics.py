"""Process-wide float settings: subnormal flushing (on where the CPU supports it, and the `machine` group turns it
on), and float32 matrix products exact throughout a run (no setting relaxes them)."""

import pytest
import torch

from ncsdf import train
from ncsdf.train import run
from ncsdf.utils.numerics import flush_denormals

SUBNORMAL = 1e-39  # below float32's smallest normal number (1.18e-38)


def test_flush_denormals_zeroes_subnormal_results_and_can_be_undone():
    if not flush_denormals(True):
        pytest.skip("this CPU cannot flush subnormal floats")
    try:
        assert float(torch.tensor([SUBNORMAL]) * 1.0) == 0.0
        flush_denormals(False)
        assert float(torch.tensor([SUBNORMAL]) * 1.0) > 0.0
    finally:
        flush_denormals(False)


def test_run_flushes_denormals_as_configured(tiny_cfg, tmp_path):
    if not flush_denormals(False):
        pytest.skip("this CPU cannot flush subnormal floats")
    short = ["schedule.max_steps=2", "schedule.val_every=2", "schedule.mesh_resolution=16", "~eval"]
    try:
        run(tiny_cfg(short))
        assert float(torch.tensor([SUBNORMAL]) * 1.0) == 0.0, "the default config must flush subnormals"
        assert torch.get_float32_matmul_precision() == "highest", "a run must keep fp32 products exact"
        kept = tiny_cfg(short + ["machine.flush_denormals=false"])
        kept.run_dir = str(tmp_path / "second_run")
        run(kept)
        assert float(torch.tensor([SUBNORMAL]) * 1.0) > 0.0, "machine.flush_denormals=false must keep them"
    finally:
        flush_denormals(False)


def test_machine_settings_pass_the_configured_flush_and_leave_fp32_products_exact(monkeypatch, tiny_cfg):
    """apply_machine_settings reads the `machine` group (a missing key: its default, on); no compute setting
    relaxes torch's float32 matmul precision (TF32 / bf16 for fp32 products), fast or exact."""
    calls = []
    monkeypatch.setattr(train, "flush_denormals", lambda enabled: calls.append(enabled) or True)
    monkeypatch.setattr(train, "keep_freed_memory", lambda: True)  # leave this process's malloc alone
    assert torch.get_float32_matmul_precision() == "highest"
    for overrides in ([], ["compute=exact"], ["hidden_precision=bf16"]):
        train.apply_machine_settings(tiny_cfg(overrides).machine)
        assert torch.get_float32_matmul_precision() == "highest", overrides
    train.apply_machine_settings(tiny_cfg(["machine.flush_denormals=false"]).machine)
    train.apply_machine_settings(None)
    assert calls == [True, True, True, False, True]
