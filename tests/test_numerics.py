"""Subnormal flushing: on where the CPU supports it, and the training config turns it on."""

import pytest
import torch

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
        kept = tiny_cfg(short + ["flush_denormals=false"])
        kept.run_dir = str(tmp_path / "second_run")
        run(kept)
        assert float(torch.tensor([SUBNORMAL]) * 1.0) > 0.0, "flush_denormals=false must keep them"
    finally:
        flush_denormals(False)
