"""`score_mesh`: the one evaluation path, used by the training callback, `ncsdf-eval` and `LoadedRun`.

Loads the GT, runs the protocol, and returns the metrics payload; optionally writes it as JSON (the caller
names the file: a run's is ncsdf.run_dir.METRICS) and the pictures (distance-coloured meshes, P/R/F curve).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path

import trimesh

from ncsdf.data.scene import Scene
from ncsdf.eval.cameras import EvalCameras, cameras_from_scene, load_scannet_cameras
from ncsdf.eval.io import MeshEvalError, check_mesh, load_mesh
from ncsdf.eval.protocols import EvalSettings, evaluate_meshes
from ncsdf.eval.report import COLUMNS, format_table, write_json

log = logging.getLogger(__name__)


def scene_cameras(scene: Scene, settings: EvalSettings) -> EvalCameras | None:
    """Evaluation cameras of a scene: its ScanNet pose/intrinsics folder when set, else its own cameras."""
    if settings.protocol == "none":
        return None
    if scene.eval_cameras_path is not None:
        return load_scannet_cameras(scene.eval_cameras_path, settings.frame_stride, settings.width, settings.height)
    return cameras_from_scene(scene)


def score_mesh_against(pred: trimesh.Trimesh, gt_path: Path, cameras: EvalCameras | None, settings: EvalSettings,
                       identity: dict | None = None, out_dir: Path | None = None, json_path: Path | None = None,
                       write_pictures: bool = False, label: str = "") -> dict:
    """Score a metric-world mesh against the GT mesh file; returns metrics + protocol + `identity`.

    Raises MeshEvalError for unusable input (a missing or empty mesh, nothing visible)."""
    check_mesh(pred, label or "predicted mesh", settings.pred_needs_faces())
    gt = load_mesh(gt_path, need_faces=settings.gt_needs_faces())
    result = evaluate_meshes(pred, gt, settings, cameras, vertex_masks=write_pictures)
    payload = {**result.to_json(), **(identity or {}),
               "num_cameras": len(cameras) if cameras is not None else 0}
    if write_pictures and out_dir is not None:
        from ncsdf.eval.visualize import write_pictures as write

        payload["pictures"] = write(result, out_dir)
    if json_path is not None:
        write_json(payload, json_path)
    log.info("evaluation (%s, %s points):\n%s", settings.protocol, settings.point_set,
             format_table(result.metrics, label))
    return payload


def score_mesh(pred: trimesh.Trimesh, scene: Scene, settings: EvalSettings, out_dir: Path | None = None,
               write_pictures: bool = False, identity: dict | None = None, json_path: Path | None = None) -> dict:
    """`score_mesh_against` a scene's GT with the scene's cameras; writes the payload to `json_path` and the
    pictures into `out_dir` when given. A mesh that cannot be scored (empty, unseen) is recorded as an error
    payload."""
    if scene.gt_mesh_path is None:
        raise MeshEvalError(f"scene {scene.name} has no GT mesh to evaluate against")
    identity = {"scene": scene.name, "gt": str(scene.gt_mesh_path), **(identity or {})}
    try:
        cameras = scene_cameras(scene, settings)
        return score_mesh_against(pred, scene.gt_mesh_path, cameras, settings, identity, out_dir, json_path,
                                  write_pictures, label=scene.name)
    except MeshEvalError as exc:
        # A run whose mesh is empty or unseen is a result, not a crash: record why and move on.
        log.error("evaluation: %s", exc)
        payload = {"error": str(exc), "protocol": settings.protocol, "threshold": settings.threshold, **identity}
        if json_path is not None:
            write_json(payload, json_path)
        return payload


class Evaluate:
    """A run's evaluation (the `eval` config group): score the final mesh against the scene's GT,
    write the metrics to the caller's `metrics_path` (MeshExport: `<run dir>/metrics.json`; None: none) and the
    pictures into the run directory, log the metrics.

    `device: auto` rasterises on the training device when it is a GPU, else on the CPU."""

    def __init__(self, settings: EvalSettings, write_pictures: bool = True, device: str = "auto") -> None:
        self.settings = settings
        self.write_pictures = write_pictures
        self.device = device

    def __call__(self, mesh: trimesh.Trimesh, scene: Scene, run_dir: Path, mesh_path: Path, module_device: str = "cpu",
                 loggers=(), step: int = 0, metrics_path: Path | None = None) -> dict | None:
        if scene.gt_mesh_path is None:
            log.warning("evaluation: scene %s has no GT mesh; skipping mesh evaluation", scene.name)
            return None
        if self.device != "auto":
            device = self.device
        else:
            device = str(module_device) if str(module_device).startswith("cuda") else "cpu"
        settings = replace(self.settings, device=device)
        identity = {"run": Path(run_dir).name, "run_dir": str(run_dir), "pred": str(mesh_path)}
        payload = score_mesh(mesh, scene, settings, out_dir=Path(run_dir), write_pictures=self.write_pictures,
                             identity=identity, json_path=metrics_path)
        if "error" not in payload:
            from ncsdf.loggers import log_eval_metrics

            log_eval_metrics(loggers, payload, step, keys=[k for k, _ in COLUMNS])
        return payload
