"""The Evaluate callback on a fake finished run, and the eval config group."""

import json
import logging
from pathlib import Path
from types import SimpleNamespace

import hydra
import numpy as np
import pytest
import trimesh
from omegaconf import OmegaConf

from ncsdf.callbacks.evaluate import Evaluate
from ncsdf.data.scene import Scene

CONF = Path(__file__).resolve().parents[1] / "conf" / "eval"


def plane(z: float, n: int = 41, size: float = 2.0) -> trimesh.Trimesh:
    x, y = np.meshgrid(np.linspace(-size / 2, size / 2, n), np.linspace(-size / 2, size / 2, n), indexing="ij")
    v = np.stack([x, y, np.full_like(x, z)], -1).reshape(-1, 3)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    return trimesh.Trimesh(v, np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]), process=False)


class RecordingLogger:
    def __init__(self):
        self.calls = []

    def log_metrics(self, metrics, step):
        self.calls.append((metrics, step))


def make_run(tmp_path, gt: bool = True):
    n, h, w = 1, 24, 32
    normals = np.zeros((n, h, w, 3), np.float32)
    normals[..., 2] = 1
    scale = np.diag([2.0, 2.0, 2.0, 1.0])  # normalized -> metric: x2
    scene = Scene("room0", np.full((n, h, w, 3), 0.5, np.float32), normals,
                  np.array([[[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]]], np.float32),
                  np.eye(4, dtype=np.float32)[None], scale)
    run = tmp_path / "2026-01-01_run7"
    run.mkdir()
    plane(1.02).export(run / "mesh.ply")
    if gt:
        plane(1.0).export(tmp_path / "gt.ply")
        scene.gt_mesh_path = tmp_path / "gt.ply"
    logger = RecordingLogger()
    trainer = SimpleNamespace(is_global_zero=True, default_root_dir=str(run), datamodule=SimpleNamespace(scene=scene),
                              loggers=[logger], global_step=123)
    return trainer, logger, run


def test_writes_metrics_json_pictures_and_logs(tmp_path):
    trainer, logger, run = make_run(tmp_path)
    Evaluate("visibility", 0.05, "surface", num_surface_points=50000, device="cpu").on_fit_end(trainer, None)
    m = json.loads((run / "metrics.json").read_text())
    assert m["run"] == "2026-01-01_run7" and m["scene"] == "room0" and m["protocol"] == "visibility"
    assert m["acc"] == pytest.approx(0.02, abs=2e-3) and m["fscore"] == 1.0
    assert m["params"]["depth_tolerance"] == 0.02 and m["num_cameras"] == 1
    for name in ("eval_pred_dist.ply", "eval_gt_dist.ply", "eval_prf.png"):
        assert (run / name).is_file()
    (metrics, step), = logger.calls
    assert step == 123 and metrics["eval/fscore"] == 1.0 and set(metrics) >= {"eval/acc", "eval/chamfer"}


def test_rank_nonzero_and_missing_gt_do_nothing(tmp_path, caplog):
    trainer, logger, run = make_run(tmp_path, gt=False)
    with caplog.at_level(logging.WARNING):
        Evaluate("none", 0.05, "vertices").on_fit_end(trainer, None)
    assert "no GT mesh" in caplog.text and not (run / "metrics.json").exists() and not logger.calls
    trainer.is_global_zero = False
    trainer.datamodule.scene.gt_mesh_path = run / "mesh.ply"
    Evaluate("none", 0.05, "vertices").on_fit_end(trainer, None)
    assert not (run / "metrics.json").exists()


def test_wandb_logger_gets_summary_and_table(tmp_path):
    from lightning.pytorch.loggers import WandbLogger

    trainer, _, run = make_run(tmp_path)
    wb = WandbLogger(mode="disabled", save_dir=str(tmp_path))
    trainer.loggers = [wb]
    Evaluate("none", 0.05, "vertices", write_pictures=False).on_fit_end(trainer, None)
    assert wb.experiment.summary["eval/fscore"] == 1.0


@pytest.mark.parametrize("name", ["none", "visibility", "monosdf"])
def test_config_group_instantiates(name):
    cfg = OmegaConf.load(CONF / f"{name}.yaml")
    cb = hydra.utils.instantiate(cfg)
    assert isinstance(cb, Evaluate) and cb.protocol == name and cb.threshold == 0.05
    if name == "monosdf":
        s = cb.settings
        assert (s.tsdf_voxel, s.tsdf_trunc, s.depth_trunc, s.near, s.frame_stride) == (0.01, 0.03, 5.0, 0.05, 10)
        assert (s.width, s.height, s.cull_backfaces, cb.points) == (1296, 968, True, "vertices")


def test_empty_exported_mesh_is_recorded_not_raised(tmp_path, caplog):
    trainer, logger, run = make_run(tmp_path)
    trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)).export(run / "mesh.ply")
    with caplog.at_level(logging.ERROR):
        Evaluate("none", 0.05, "vertices").on_fit_end(trainer, None)
    m = json.loads((run / "metrics.json").read_text())
    assert "mesh is empty" in m["error"] and m["run"] == run.name and not logger.calls


def test_missing_exported_mesh_is_a_clear_error(tmp_path):
    trainer, _, run = make_run(tmp_path)
    (run / "mesh.ply").unlink()
    with pytest.raises(ValueError, match="mesh.ply: no exported mesh"):
        Evaluate("none", 0.05, "vertices").on_fit_end(trainer, None)
