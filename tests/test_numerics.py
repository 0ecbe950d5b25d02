"""Process-wide float settings: subnormal flushing (on where the CPU supports it, and the training config turns
it on) and the float32 matmul precision (the config's, checked)."""

import pytest
import torch

from ncsdf import train
from ncsdf.train import run
from ncsdf.utils.numerics import float32_matmul_precision, flush_denormals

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
        kept = tiny_cfg(short + ["flush_denormals=false"])
        kept.run_dir = str(tmp_path / "second_run")
        run(kept)
        assert float(torch.tensor([SUBNORMAL]) * 1.0) > 0.0, "flush_denormals=false must keep them"
    finally:
        flush_denormals(False)


def test_a_run_sets_the_configured_float32_matmul_precision_and_refuses_others(monkeypatch, tiny_cfg):
    monkeypatch.setattr(train, "flush_denormals", lambda enabled: True)  # leave this process's float mode alone
    assert torch.get_float32_matmul_precision() == "highest"
    try:
        train.apply_process_settings(tiny_cfg(["float32_matmul_precision=high"]))
        assert torch.get_float32_matmul_precision() == "high"
        train.apply_process_settings(tiny_cfg())  # the default: exact fp32 again
        assert torch.get_float32_matmul_precision() == "highest"
        train.apply_process_settings(tiny_cfg(["float32_matmul_precision=medium"]))
        assert torch.get_float32_matmul_precision() == "medium"
        train.apply_process_settings(tiny_cfg(["compute=exact"]))
        assert torch.get_float32_matmul_precision() == "highest"  # the exact path is exact fp32
        with pytest.raises(ValueError, match="float32_matmul_precision must be one of"):
            train.apply_process_settings(tiny_cfg(["float32_matmul_precision=tf32"]))
    finally:
        float32_matmul_precision("highest")
