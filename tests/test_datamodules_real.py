"""ScanNet, ICL-NUIM and sdfstudio DataModules: compose their configs, train a few steps on fixture
data, export a mesh and evaluate it with the dataset's protocol; missing data gives a clear error."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from test_readers_fixtures import ROOM, room_scene, write_scannet_layout

from ncsdf.data.readers.icl import write_icl
from ncsdf.data.readers.sdfstudio import write_sdfstudio
from ncsdf.data.modules.scannet import ScanNetDataModule
from ncsdf.data.modules.icl import ICLDataModule
from ncsdf.data.samplers import RandomPixelSampler
from ncsdf.data.scene import SceneError
from ncsdf.train import run

W, H = 24, 18
FAST = ["schedule.max_steps=3", "schedule.val_every=3", "schedule.mesh_resolution=32", "schedule.n_samples=8",
        "schedule.n_importance=8", "schedule.up_sample_steps=1", "schedule.rays_per_batch=64"]


@pytest.fixture(scope="module")
def scene():
    return room_scene(4, W, H)


def _fit(tiny_cfg, extra):
    cfg = tiny_cfg(FAST + ["eval.write_pictures=false"] + extra)
    assert cfg.eval is not None
    return cfg, run(cfg)


# How far outside the GT's bounding box a mesh may reach, metres. A 3-step fit is still close to its initial
# SDF, whose surface spans much of the reconstruction cube; MonoSDF's normalisation pads the camera box by
# norm_margin = 3 m, i.e. 1.5 m a side, so that is what the cube can add to a room that holds the cameras.
MESH_MARGIN_M = 1.5


def _assert_fscore_and_mesh(run_dir, fscore, gt_path, scale_mat) -> dict:
    """The run's metrics.json holds a finite F-score in [0, 1] (the one run() returned); its mesh.ply is a
    real surface (> 100 vertices and faces, finite) in metric world, inside the metric image of the
    normalised cube [-1, 1]^3 it was extracted from (scale_mat) and inside the GT's bounding box enlarged by
    MESH_MARGIN_M on every side. Returns the metrics."""
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert np.isfinite(metrics["fscore"]) and 0.0 <= metrics["fscore"] <= 1.0, metrics
    assert fscore is not None and fscore == pytest.approx(metrics["fscore"])
    assert (run_dir / "mesh.ply").is_file()
    mesh = trimesh.load(run_dir / "mesh.ply", process=False)
    assert len(mesh.vertices) > 100 and len(mesh.faces) > 100, (len(mesh.vertices), len(mesh.faces))
    assert np.all(np.isfinite(mesh.vertices))
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    cube = trimesh.transform_points(corners, scale_mat)
    tol = 1e-3 * float(np.ptp(cube, axis=0).max())
    assert np.all(mesh.bounds[0] >= cube.min(0) - tol) and np.all(mesh.bounds[1] <= cube.max(0) + tol), \
        (mesh.bounds, cube.min(0), cube.max(0))
    lo, hi = trimesh.load(gt_path, process=False).bounds
    assert np.all(mesh.bounds[0] >= lo - MESH_MARGIN_M) and np.all(mesh.bounds[1] <= hi + MESH_MARGIN_M), \
        (mesh.bounds, lo, hi)
    return metrics


def test_scannet_trains_and_evaluates_monosdf(scene, tmp_path, tiny_cfg):
    write_scannet_layout(scene, tmp_path / "data")
    cfg, fscore = _fit(tiny_cfg, [
        "dataset=scannet/scene0050", f"dataset.data_root={tmp_path / 'data'}", "eval=monosdf",
        f"eval.settings.width={W}", f"eval.settings.height={H}", "eval.settings.frame_stride=1", "eval.settings.tsdf_voxel=0.05", "eval.settings.tsdf_trunc=0.15",
    ])
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["protocol"] == "monosdf" and metrics["num_cameras"] == 4
    assert metrics["gt"].endswith("GTmesh_lowres/0050_00.obj")
    assert fscore is not None and np.isfinite(fscore)


def test_icl_trains_and_evaluates_visibility(scene, tmp_path, tiny_cfg):
    write_icl(scene, tmp_path / "data" / "icl" / "lr_kt2", trajectory=2)
    gt = tmp_path / "data" / "icl" / "living_room_obj_mtl" / "living-room.obj"
    gt.parent.mkdir(parents=True)
    ROOM.mesh().export(gt)
    _, fscore = _fit(tiny_cfg, ["dataset=icl/lr_kt2", f"dataset.data_root={tmp_path / 'data'}",
                                "dataset.frame_stride=1", "eval=visibility", "eval.settings.num_surface_points=2000"])
    metrics = _assert_fscore_and_mesh(tmp_path / "run", fscore, gt, scene.scale_mat)
    assert metrics["protocol"] == "visibility" and metrics["scene"] == "icl_lr_kt2"


def test_sdfstudio_trains_and_evaluates(scene, tmp_path, tiny_cfg):
    root = write_sdfstudio(scene, tmp_path / "scene")
    gt = tmp_path / "gt.ply"
    ROOM.mesh().export(gt)
    _, fscore = _fit(tiny_cfg, ["dataset=sdfstudio/generic", f"dataset.root={root}", f"dataset.gt_mesh={gt}",
                                "eval=visibility", "eval.settings.num_surface_points=2000"])
    metrics = _assert_fscore_and_mesh(tmp_path / "run", fscore, gt, scene.scale_mat)
    assert metrics["protocol"] == "visibility"


def test_missing_scannet_says_what_to_download(tmp_path):
    dm = ScanNetDataModule(data_root=str(tmp_path), scene_id="scene0616_00",
                           sampler=lambda s: RandomPixelSampler(s))
    with pytest.raises(SceneError) as info:
        dm.setup("fit")
    msg = str(info.value)
    assert "scan4" in msg and "scannet.tar" in msg and "NCSDF_DATA" in msg


def test_missing_icl_says_what_to_download(tmp_path):
    dm = ICLDataModule(data_root=str(tmp_path), trajectory=3, sampler=lambda s: RandomPixelSampler(s))
    with pytest.raises(SceneError) as info:
        dm.setup("fit")
    msg = str(info.value)
    assert "lr_kt3" in msg and "living_room_traj3_frei_png" in msg


def test_missing_data_is_the_last_line(tmp_path, tiny_cfg, capsys):
    cfg = tiny_cfg(["dataset=scannet/scene0084", f"dataset.data_root={tmp_path}"])
    with pytest.raises(SystemExit):
        run(cfg)
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith("error: ") and "scan2" in last and "scannet.tar" in last


@pytest.mark.parametrize("name", ["scannet/scene0050", "scannet/scene0084", "scannet/scene0580", "scannet/scene0616",
                                  "icl/lr_kt0", "icl/lr_kt1", "icl/lr_kt2", "icl/lr_kt3", "sdfstudio/generic"])
def test_dataset_configs_compose(name, tiny_cfg):
    cfg = tiny_cfg([f"dataset={name}", "dataset.data_root=/x" if "sdfstudio" not in name else "dataset.root=/x"])
    expected = "monosdf" if name.startswith("scannet") else "visibility"  # ScanNet configs select their protocol
    assert cfg.eval.settings.protocol == expected
    assert cfg.dataset._target_.startswith("ncsdf.data.")
