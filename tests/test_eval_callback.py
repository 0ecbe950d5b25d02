"""A run's evaluation (`Evaluate`, called by MeshExport with the final mesh) and the eval config group."""

import json
import logging
from pathlib import Path

import hydra
import numpy as np
import pytest
import trimesh
from omegaconf import OmegaConf

from ncsdf.data.scene import Scene
from ncsdf.eval.protocols import EvalSettings
from ncsdf.eval.score import Evaluate
from ncsdf.run_dir import METRICS, write_mesh

CONF = Path(__file__).resolve().parents[1] / "ncsdf" / "conf" / "eval"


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
    mesh = write_mesh(plane(1.02), run / "mesh.ply", {"step": 123})
    if gt:
        plane(1.0).export(tmp_path / "gt.ply")
        scene.gt_mesh_path = tmp_path / "gt.ply"
    return scene, mesh, run


def evaluate(protocol, points, scene, mesh, run, loggers=(), write_pictures=True, **settings):
    evaluator = Evaluate(EvalSettings(protocol, 0.05, points, **settings), write_pictures=write_pictures, device="cpu")
    return evaluator(mesh, scene, run, run / "mesh.ply", "cpu", loggers, 123, metrics_path=run / METRICS)


def test_writes_metrics_json_pictures_and_logs(tmp_path):
    scene, mesh, run = make_run(tmp_path)
    logger = RecordingLogger()
    evaluate("visibility", "surface", scene, mesh, run, [logger], num_surface_points=50000)
    m = json.loads((run / "metrics.json").read_text())
    assert m["run"] == "2026-01-01_run7" and m["scene"] == "room0" and m["protocol"] == "visibility"
    assert m["acc"] == pytest.approx(0.02, abs=2e-3) and m["fscore"] == 1.0
    assert m["params"]["depth_tolerance"] == 0.02 and m["num_cameras"] == 1
    for name in ("eval_pred_dist.ply", "eval_gt_dist.ply", "eval_prf.png"):
        assert (run / name).is_file()
    (metrics, step), = logger.calls
    assert step == 123 and metrics["eval/fscore"] == 1.0 and set(metrics) >= {"eval/acc", "eval/chamfer"}


def test_missing_gt_does_nothing(tmp_path, caplog):
    scene, mesh, run = make_run(tmp_path, gt=False)
    logger = RecordingLogger()
    with caplog.at_level(logging.WARNING):
        assert evaluate("none", "vertices", scene, mesh, run, [logger]) is None
    assert "no GT mesh" in caplog.text and not (run / "metrics.json").exists() and not logger.calls


def test_scoring_in_memory_equals_scoring_the_written_file(tmp_path):
    """MeshExport hands the mesh it wrote to the evaluation: the same numbers as reading mesh.ply back."""
    from ncsdf.eval.io import load_mesh

    scene, mesh, run = make_run(tmp_path)
    wobbly = plane(1.02)
    wobbly.vertices = wobbly.vertices + np.random.default_rng(0).normal(0, 1e-3, wobbly.vertices.shape) / 3.0
    written = write_mesh(wobbly, run / "wobbly.ply", {"step": 1})
    reread = load_mesh(run / "wobbly.ply")
    assert np.array_equal(written.vertices, reread.vertices) and np.array_equal(written.faces, reread.faces)
    a = evaluate("none", "vertices", scene, written, run, write_pictures=False)
    b = evaluate("none", "vertices", scene, reread, run, write_pictures=False)
    assert {k: a[k] for k in ("acc", "comp", "fscore")} == {k: b[k] for k in ("acc", "comp", "fscore")}


def test_wandb_logger_gets_summary_and_table(tmp_path):
    from lightning.pytorch.loggers import WandbLogger

    scene, mesh, run = make_run(tmp_path)
    wb = WandbLogger(mode="disabled", save_dir=str(tmp_path))
    evaluate("none", "vertices", scene, mesh, run, [wb], write_pictures=False)
    assert wb.experiment.summary["eval/fscore"] == 1.0


@pytest.mark.parametrize("name", ["none", "visibility", "monosdf"])
def test_config_group_instantiates(name):
    cfg = OmegaConf.load(CONF / f"{name}.yaml")
    evaluator = hydra.utils.instantiate(cfg)
    s = evaluator.settings
    assert isinstance(evaluator, Evaluate) and s.protocol == name and s.threshold == 0.05
    if name == "monosdf":
        assert (s.tsdf_voxel, s.tsdf_trunc, s.depth_trunc, s.near, s.frame_stride) == (0.01, 0.03, 5.0, 0.05, 10)
        assert (s.width, s.height, s.cull_backfaces, s.point_set) == (1296, 968, True, "vertices")


def test_empty_exported_mesh_is_recorded_not_raised(tmp_path, caplog):
    scene, _, run = make_run(tmp_path)
    logger = RecordingLogger()
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    with caplog.at_level(logging.ERROR):
        evaluate("none", "vertices", scene, empty, run, [logger])
    m = json.loads((run / "metrics.json").read_text())
    assert "mesh is empty" in m["error"] and m["run"] == run.name and not logger.calls


def test_bad_settings_are_rejected_at_construction():
    with pytest.raises(ValueError, match="unknown protocol"):
        EvalSettings(protocol="chamfer")
    with pytest.raises(ValueError, match="threshold must be positive"):
        EvalSettings(threshold=0.0)
