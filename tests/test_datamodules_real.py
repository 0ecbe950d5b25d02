"""ScanNet, ICL-NUIM and sdfstudio DataModules: compose their configs, train a few steps on fixture
data, export a mesh and evaluate it with the dataset's protocol; missing data gives a clear error."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_readers_fixtures import ROOM, room_scene, write_scannet_layout

from ncsdf.data.readers.icl import write_icl
from ncsdf.data.readers.sdfstudio import write_sdfstudio
from ncsdf.data.scannet import ScanNetDataModule
from ncsdf.data.icl import ICLDataModule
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
    assert cfg.dataset.eval_protocol == cfg.eval.protocol
    assert cfg.eval is not None
    return cfg, run(cfg)


def test_scannet_trains_and_evaluates_monosdf(scene, tmp_path, tiny_cfg):
    write_scannet_layout(scene, tmp_path / "data")
    cfg, fscore = _fit(tiny_cfg, [
        "dataset=scannet/scene0050", f"dataset.data_root={tmp_path / 'data'}", "eval=monosdf",
        f"eval.width={W}", f"eval.height={H}", "eval.frame_stride=1", "eval.tsdf_voxel=0.05", "eval.tsdf_trunc=0.15",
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
    _fit(tiny_cfg, ["dataset=icl/lr_kt2", f"dataset.data_root={tmp_path / 'data'}", "dataset.frame_stride=1",
                    "eval=visibility", "eval.num_surface_points=2000"])
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["protocol"] == "visibility" and metrics["scene"] == "icl_lr_kt2"


def test_sdfstudio_trains_and_evaluates(scene, tmp_path, tiny_cfg):
    root = write_sdfstudio(scene, tmp_path / "scene")
    gt = tmp_path / "gt.ply"
    ROOM.mesh().export(gt)
    _fit(tiny_cfg, ["dataset=sdfstudio/generic", f"dataset.root={root}", f"dataset.gt_mesh={gt}",
                    "eval=visibility", "eval.num_surface_points=2000"])
    assert json.loads((tmp_path / "run" / "metrics.json").read_text())["protocol"] == "visibility"


def test_missing_scannet_says_what_to_download(tmp_path):
    dm = ScanNetDataModule(data_root=str(tmp_path), scene_id="scene0616_00",
                           sampler=lambda s: RandomPixelSampler(s), max_steps=1)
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
    assert cfg.dataset.eval_protocol in ("monosdf", "visibility")
    assert cfg.dataset._target_.startswith("ncsdf.data.")
