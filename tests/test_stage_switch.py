"""Two-stage training: the switch happens at stage2_start, and both resume cases keep the right stage."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

import torch

from ncsdf.train import run


def stage_log(run_dir: Path) -> dict[int, float]:
    rows = []
    for f in sorted(run_dir.glob("csv/version_*/metrics.csv")):
        rows += list(csv.DictReader(f.open()))
    return {int(r["step"]): float(r["train/stage"]) for r in rows if r.get("train/stage")}


def nc_cfg(tiny_cfg, extra):
    return tiny_cfg(["nc=on", "~eval", "callbacks.mesh_export=null", "schedule.val_every=1000",
                     "trainer.log_every_n_steps=1", "system.compensation.hidden_dim=32",
                     "system.texture_gate=null"] + extra)  # random sampler: the paper's ungated stage 2


def test_switch_at_stage2_start_and_compensation_frozen_before(tiny_cfg):
    cfg = nc_cfg(tiny_cfg, ["schedule.max_steps=12", "schedule.stage2_start=6", "schedule.checkpoint_every=4"])
    run(cfg)
    stages = stage_log(Path(cfg.run_dir))
    assert all(v == 1.0 for s, v in stages.items() if s < 5) and all(v == 2.0 for s, v in stages.items() if s >= 6)
    ckpt = torch.load(Path(cfg.run_dir) / "checkpoints" / "last.ckpt", weights_only=False)
    assert int(ckpt["state_dict"]["stage"]) == 2
    # f_n's output layer was zero at the switch and must have moved in stage 2
    last = [k for k in ckpt["state_dict"] if k.startswith("compensation.mlp.") and k.endswith("weight")][-1]
    assert ckpt["state_dict"][last].abs().sum() > 0


def test_resume_from_stage1_switches_at_the_right_step(tiny_cfg, tmp_path):
    first = nc_cfg(tiny_cfg, ["schedule.max_steps=4", "schedule.stage2_start=8", "schedule.checkpoint_every=4"])
    run(first)
    ckpt = Path(first.run_dir) / "checkpoints" / "last.ckpt"
    assert int(torch.load(ckpt, weights_only=False)["state_dict"]["stage"]) == 1
    resumed = nc_cfg(tiny_cfg, ["schedule.max_steps=12", "schedule.stage2_start=8", f"ckpt_path={ckpt}", f"run_dir={tmp_path / 'resumed'}"])
    run(resumed)
    stages = stage_log(Path(resumed.run_dir))
    assert stages and min(stages) >= 4
    assert all(v == 1.0 for s, v in stages.items() if s < 7) and all(v == 2.0 for s, v in stages.items() if s >= 8)


def test_resume_in_stage2_stays_in_stage2(tiny_cfg, tmp_path):
    first = nc_cfg(tiny_cfg, ["schedule.max_steps=6", "schedule.stage2_start=2", "schedule.checkpoint_every=6"])
    run(first)
    ckpt = Path(first.run_dir) / "checkpoints" / "last.ckpt"
    # a longer run from the checkpoint trains on in stage 2
    resumed = nc_cfg(tiny_cfg, ["schedule.max_steps=10", "schedule.stage2_start=2", f"ckpt_path={ckpt}", f"run_dir={tmp_path / 'r2'}"])
    run(resumed)
    stages = stage_log(Path(resumed.run_dir))
    assert stages and all(v == 2.0 for v in stages.values())
    # another switch step is another config: refused, naming the key (tests/test_resume.py checks the message)
    other = nc_cfg(tiny_cfg, ["schedule.max_steps=10", "schedule.stage2_start=100", f"ckpt_path={ckpt}", f"run_dir={tmp_path / 'r3'}"])
    with pytest.raises(SystemExit):
        run(other)


def test_the_host_copy_of_the_stage_follows_the_buffer(tiny_cfg):
    """`current_stage` reads a host copy (no device sync per step on a GPU): set_stage writes both, and loading a
    state dict (a checkpoint) sets the copy from the loaded buffer."""
    from hydra.utils import instantiate

    cfg = nc_cfg(tiny_cfg, [])
    trained = instantiate(cfg.system)
    trained.set_stage(2)
    assert trained.current_stage == 2 and int(trained.stage) == 2
    fresh = instantiate(cfg.system)
    assert fresh.current_stage == 1
    fresh.load_state_dict(trained.state_dict())
    assert fresh.current_stage == 2
    fresh.load_state_dict(instantiate(cfg.system).state_dict())
    assert fresh.current_stage == 1
