"""A tiny Hydra multirun through launch.py writes one run directory per job and a summary table."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_tiny_multirun_writes_jobs_and_summary(tmp_path):
    sweep_dir = tmp_path / "sweep"
    cmd = [
        sys.executable, "launch.py", "-m", "+row=mlp_baseline,ours", "dataset=analytic/tiny", "eval=none",
        "schedule=smoke", "schedule.max_steps=4", "schedule.val_every=4", "schedule.stage2_start=2", "schedule.mesh_resolution=48",
        "geometry.hidden_dim=64", "system.color.hidden_dim=16",
        "trainer.enable_progress_bar=false", f"hydra.sweep.dir={sweep_dir}", "hydra.sweep.subdir=${hydra.job.num}",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = sorted(p.name for p in sweep_dir.iterdir() if p.is_dir())
    assert jobs == ["0", "1"]
    for job in jobs:
        assert (sweep_dir / job / "mesh.ply").is_file()
        assert (sweep_dir / job / "metrics.json").is_file()
    rows = list(csv.DictReader((sweep_dir / "jobs.csv").open()))
    assert [r["overrides"] for r in rows] == ["+row=mlp_baseline", "+row=ours"]
    assert all(r["fscore"] != "" for r in rows)
    summary = (sweep_dir / "summary.md").read_text()
    assert "| job | overrides |" in summary and "| MLP(baseline) |" in summary and "| Ours |" in summary
