"""The same seed on the same machine and software gives identical metrics and an identical mesh; another
seed does not."""

from __future__ import annotations

import json
from pathlib import Path

from ncsdf.train import run

SHORT = ["nc=on", "sampler=ips", "system.compensation.hidden_dim=16", "schedule.max_steps=6", "schedule.stage2_start=3",
         "schedule.val_every=6", "schedule.mesh_resolution=40", "eval.settings.num_surface_points=5000",
         "eval.write_pictures=false"]


def fit(tiny_cfg, tmp_path: Path, name: str, seed: int) -> tuple[dict, bytes]:
    out = tmp_path / name
    run(tiny_cfg(SHORT + [f"seed={seed}", f"run_dir={out}"]))
    metrics = json.loads((out / "metrics.json").read_text())
    return {k: metrics[k] for k in ("acc", "comp", "prec", "recall", "fscore", "normal_consistency")}, \
        (out / "mesh.ply").read_bytes()


def test_same_seed_same_metrics_and_mesh(tiny_cfg, tmp_path):
    first, first_mesh = fit(tiny_cfg, tmp_path, "a", 0)
    second, second_mesh = fit(tiny_cfg, tmp_path, "b", 0)
    other, other_mesh = fit(tiny_cfg, tmp_path, "c", 1)
    assert first == second and first_mesh == second_mesh
    assert other_mesh != first_mesh
