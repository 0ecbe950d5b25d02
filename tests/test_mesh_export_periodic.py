"""MeshExport's periodic meshes, and the final mesh copied (not re-extracted) when it falls on one."""

from __future__ import annotations

import json
from pathlib import Path

from ncsdf.train import run


def test_periodic_meshes_and_final_copy(tiny_cfg):
    cfg = tiny_cfg(["~eval", "schedule.max_steps=4", "schedule.val_every=1000", "schedule.mesh_resolution=32",
                    "callbacks.mesh_export.every_n_steps=2"])
    run(cfg)
    run_dir = Path(cfg.run_dir)
    assert sorted(p.name for p in (run_dir / "meshes").glob("*.ply")) == ["step_000002.ply", "step_000004.ply"]
    assert json.loads((run_dir / "meshes" / "step_000002.json").read_text())["step"] == 2
    final = run_dir / "mesh.ply"
    assert final.read_bytes() == (run_dir / "meshes" / "step_000004.ply").read_bytes()
    assert json.loads((run_dir / "mesh.json").read_text())["step"] == 4


def test_final_mesh_extracted_when_not_on_a_periodic_step(tiny_cfg):
    cfg = tiny_cfg(["~eval", "schedule.max_steps=3", "schedule.val_every=1000", "schedule.mesh_resolution=32",
                    "callbacks.mesh_export.every_n_steps=2"])
    run(cfg)
    run_dir = Path(cfg.run_dir)
    assert [p.name for p in (run_dir / "meshes").glob("*.ply")] == ["step_000002.ply"]
    assert json.loads((run_dir / "mesh.json").read_text())["step"] == 3
    assert (run_dir / "mesh.ply").stat().st_size > 0
