"""Launchers as configs: local parallel jobs (joblib, one torch thread per job on 2 cores) and submitit
(its local executor stands in for SLURM), each running a tiny two-job sweep through launch.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ncsdf.train import job_threads

ROOT = Path(__file__).resolve().parents[1]
TINY = ["+row=mlp_baseline", "dataset=analytic/tiny", "schedule=smoke", "schedule.max_steps=3", "schedule.val_every=3",
        "schedule.mesh_resolution=32", "eval.settings.num_surface_points=2000", "eval.write_pictures=false",
        "trainer.enable_progress_bar=false", "seed=0,1"]


def sweep(tmp_path: Path, launcher: str) -> tuple[Path, str]:
    out = tmp_path / "sweep"
    cmd = [sys.executable, "launch.py", "-m", f"hydra/launcher={launcher}", *TINY, f"hydra.sweep.dir={out}"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out, proc.stdout + proc.stderr


def test_explicit_threads_win_and_auto_outside_a_launcher_is_torch_default():
    assert job_threads(3) == 3 and job_threads("2") == 2
    assert job_threads("auto") is None and job_threads(None) is None


def test_the_machine_groups_threads_set_torchs_threads(monkeypatch):
    """`machine.threads` (the machine group, ncsdf/conf/machine/default.yaml) reaches torch; `auto` outside a launcher
    leaves torch's default."""
    import torch

    from ncsdf import train
    from tests.conftest import compose_config

    monkeypatch.setattr(train, "flush_denormals", lambda enabled: True)  # leave this process's float mode alone
    monkeypatch.setattr(train, "keep_freed_memory", lambda: True)  # and its malloc
    before = torch.get_num_threads()
    try:
        assert compose_config([]).machine.threads == "auto"
        train.apply_machine_settings(compose_config(["machine.threads=1"]).machine)
        assert torch.get_num_threads() == 1
        torch.set_num_threads(2)
        train.apply_machine_settings(compose_config([]).machine)
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def test_parallel_launcher_runs_jobs_with_one_thread_each(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_joblib_launcher")
    out, _ = sweep(tmp_path, "parallel")
    jobs = sorted(p.parent for p in out.rglob("metrics.json"))  # job folders nest at dataset=analytic/tiny
    assert len(jobs) == 2 and (out / "summary.md").is_file()
    import os

    expected = max(1, (os.cpu_count() or 1) // 2)
    for job in jobs:
        assert f"torch threads: {expected}" in (job / "launch.log").read_text()


def test_submitit_local_executor_runs_the_sweep(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    out, _ = sweep(tmp_path, "submitit_local")
    assert len(list(out.rglob("metrics.json"))) == 2
    assert (out / ".submitit").is_dir() and (out / "summary.md").is_file()


def test_slurm_config_composes_with_one_gpu_per_job():
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "ncsdf" / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["hydra/launcher=slurm"], return_hydra_config=True)
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher") and launcher.gpus_per_node == 1 and launcher.timeout_min == 120
