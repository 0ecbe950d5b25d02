"""A tiny fit on the analytic room through the real entry path (compose -> ncsdf.train.run)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ncsdf.data.analytic import AnalyticRoom
from ncsdf.eval.metrics import nearest
from ncsdf.train import run


def read_losses(run_dir: Path) -> list[float]:
    (metrics,) = run_dir.glob("csv/version_*/metrics.csv")
    rows = list(csv.DictReader(metrics.open()))
    return [float(r["train/loss_total"]) for r in rows if r.get("train/loss_total")]


def assert_mesh_near_the_room(mesh: trimesh.Trimesh, room: AnalyticRoom) -> None:
    """The mesh (metric world) lies on the room and covers it. Scored inside the room (beyond the walls nothing is
    observed): accuracy, the mean |SDF| at its vertices, under 7.5% of the room's size (0.3 m), and completeness,
    the mean distance from the true surface's points to the nearest vertex, under 10% (0.4 m). Completeness is what
    tells a fit from the untrained inside-out sphere: 0.47-0.67 m for it, 0.25-0.33 m after these tests' few hundred
    steps (seeds 0-2), where accuracy is 0.26 m for the sphere and 0.19-0.26 m trained."""
    inside = np.all(np.abs(mesh.vertices) < np.asarray(room.room_half) + 0.1, axis=1)
    assert inside.mean() > 0.5
    room_size = 2 * max(room.room_half)
    accuracy = np.abs(room.sdf(mesh.vertices[inside])).mean()
    completeness = nearest(room.mesh().vertices, mesh.vertices[inside])[0].mean()
    assert accuracy < 0.075 * room_size, f"mean distance of the mesh to the room {accuracy:.3f} m"
    assert completeness < 0.1 * room_size, f"mean distance of the room to the mesh {completeness:.3f} m"


def test_tiny_fit_lowers_loss_and_exports_a_mesh_near_the_truth(tiny_cfg):
    cfg = tiny_cfg(["schedule.max_steps=400", "schedule.val_every=400", "schedule.mesh_resolution=80", "system.lr=3e-3"])
    run(cfg)
    run_dir = Path(cfg.run_dir)
    losses = read_losses(run_dir)
    first, last = np.mean(losses[:3]), np.mean(losses[-3:])
    assert last < 0.6 * first, f"loss did not fall enough: {first:.4f} -> {last:.4f}"

    assert "ncsdf.render.sdf_cache.UpsamplingSDFCache" in (run_dir / "config_resolved.yaml").read_text()  # the default
    assert (run_dir / "checkpoints" / "last.ckpt").is_file()
    assert sorted(p.name for p in (run_dir / "val").glob("step000400_view00_*.png")) == [
        "step000400_view00_depth.png", "step000400_view00_normal_sdf.png", "step000400_view00_rgb.png"]
    mesh = trimesh.load(run_dir / "mesh.ply")
    room = AnalyticRoom()
    assert_mesh_near_the_room(mesh, room)
    faces_ok = (mesh.face_normals * room.normal(mesh.triangles_center)).sum(1) > 0
    assert faces_ok.mean() > 0.7, "triangles must face free space"


def test_a_fit_with_the_network_up_sampling_lowers_loss_and_exports_a_mesh_near_the_truth(tiny_cfg):
    """NeuS's up-sampling (`upsampling=network`, as in `compute=exact`), the default's alternative."""
    cfg = tiny_cfg(["upsampling=network", "schedule.max_steps=300", "schedule.val_every=300",
                    "schedule.mesh_resolution=64", "system.lr=3e-3"])
    run(cfg)
    run_dir = Path(cfg.run_dir)
    losses = read_losses(run_dir)
    assert np.mean(losses[-3:]) < 0.6 * np.mean(losses[:3])
    assert "UpsamplingSDFCache" not in (run_dir / "config_resolved.yaml").read_text()
    mesh = trimesh.load(run_dir / "mesh.ply")
    assert_mesh_near_the_room(mesh, AnalyticRoom())


def test_a_run_never_overwrites_an_earlier_run(tiny_cfg, capsys):
    cfg = tiny_cfg()
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True)
    (run_dir / "mesh.ply").write_text("earlier run")
    with pytest.raises(SystemExit):
        run(cfg)
    assert (run_dir / "mesh.ply").read_text() == "earlier run"
    assert "already holds the outputs of an earlier run" in capsys.readouterr().err


def test_non_finite_losses_stop_the_run_with_a_message(tiny_cfg, capsys):
    cfg = tiny_cfg(["system.lr=1e30", "system.warmup_steps=0", "schedule.max_steps=60", "+system.max_nonfinite=3"])
    with pytest.raises(SystemExit):
        run(cfg)
    err = capsys.readouterr().err
    assert "non-finite" in err and "3 steps in a row" in err
