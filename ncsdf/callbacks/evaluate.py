"""`Evaluate`: score the exported mesh against the scene's GT at the end of fit (rank zero only)."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning.pytorch as pl

from ncsdf.eval.cameras import cameras_from_scene, load_scannet_cameras
from ncsdf.eval.io import MeshEvalError, load_mesh
from ncsdf.eval.protocols import DEFAULT_POINTS, PROTOCOLS, EvalSettings, evaluate_meshes
from ncsdf.eval.report import COLUMNS, format_table, write_json

log = logging.getLogger(__name__)


class Evaluate(pl.Callback):
    """Runs the dataset's protocol on `<run dir>/mesh.ply` (written earlier by MeshExport) and writes
    `metrics.json`, distance-coloured PLYs and a P/R/F plot there; logs the metrics to every logger.

    Evaluation cameras come from `scene.eval_cameras_path` (ScanNet layout) when set, else from the
    scene's own cameras. A scene without a GT mesh is skipped with a warning.
    """

    def __init__(self, protocol: str = "visibility", threshold: float = 0.05, points: str | None = None,
                 voxel_size: float = 0.02, num_surface_points: int = 200_000, seed: int = 0, near: float = 0.05,
                 frame_stride: int = 10, width: int = 1296, height: int = 968, tsdf_voxel: float = 0.01,
                 tsdf_trunc: float = 0.03, depth_trunc: float = 5.0, cull_backfaces: bool = True,
                 depth_tolerance: float = 0.02, visibility_cull_backfaces: bool = False, device: str = "auto",
                 mesh_name: str = "mesh.ply", write_pictures: bool = True) -> None:
        if protocol not in PROTOCOLS:
            raise ValueError(f"Evaluate: unknown protocol {protocol!r}; expected one of {PROTOCOLS}")
        self.protocol = protocol
        self.threshold = float(threshold)
        self.points = points or DEFAULT_POINTS[protocol]
        self.device = device
        self.settings = EvalSettings(voxel_size, num_surface_points, seed, near, frame_stride, width, height,
                                     tsdf_voxel, tsdf_trunc, depth_trunc, cull_backfaces, depth_tolerance,
                                     visibility_cull_backfaces, "cpu")
        self.mesh_name = mesh_name
        self.write_pictures = write_pictures
        self.result_payload: dict | None = None

    def on_fit_end(self, trainer: pl.Trainer, pl_module: pl.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        scene = getattr(trainer.datamodule, "scene", None) if trainer.datamodule is not None else None
        if scene is None:
            log.warning("Evaluate: the datamodule has no `scene`; skipping mesh evaluation")
            return
        if scene.gt_mesh_path is None:
            log.warning("Evaluate: scene %s has no GT mesh; skipping mesh evaluation", scene.name)
            return
        self.result_payload = self.evaluate_run(Path(trainer.default_root_dir), scene, pl_module)
        if "error" not in self.result_payload:
            self._log(trainer, self.result_payload)

    def evaluate_run(self, run_dir: Path, scene, pl_module: pl.LightningModule | None = None) -> dict:
        """Evaluate `run_dir/mesh.ply` against `scene`'s GT; write metrics.json and pictures; return the payload."""
        mesh_path = run_dir / self.mesh_name
        if not mesh_path.is_file():
            raise MeshEvalError(f"{mesh_path}: no exported mesh to evaluate (MeshExport must run before Evaluate)")
        need_faces = self.points == "surface" or self.protocol == "visibility"
        gt = load_mesh(scene.gt_mesh_path, need_faces=need_faces)
        cameras = None
        if self.protocol != "none":
            if scene.eval_cameras_path is not None:
                s = self.settings
                cameras = load_scannet_cameras(scene.eval_cameras_path, s.frame_stride, s.width, s.height)
            else:
                cameras = cameras_from_scene(scene)
        self.settings.device = self._device(pl_module)
        identity = {"run": run_dir.name, "run_dir": str(run_dir), "scene": scene.name, "pred": str(mesh_path),
                    "gt": str(scene.gt_mesh_path), "num_cameras": len(cameras) if cameras is not None else 0}
        try:
            pred = load_mesh(mesh_path, need_faces=need_faces or self.protocol == "monosdf")
            result = evaluate_meshes(pred, gt, self.protocol, cameras, self.points, self.threshold, self.settings,
                                     vertex_masks=self.write_pictures)
        except MeshEvalError as exc:
            # A run whose mesh is empty or unseen is a result, not a crash: record why and move on.
            log.error("Evaluate: %s", exc)
            payload = {"error": str(exc), "protocol": self.protocol, "threshold": self.threshold, **identity}
            write_json(payload, run_dir / "metrics.json")
            return payload
        payload = {**result.to_json(), **identity}
        if self.write_pictures:
            from ncsdf.eval.visualize import write_pictures

            payload["pictures"] = write_pictures(result, run_dir)
        write_json(payload, run_dir / "metrics.json")
        log.info("Evaluate (%s, %s points):\n%s", self.protocol, self.points, format_table(result.metrics, scene.name))
        return payload

    def _device(self, pl_module: pl.LightningModule | None) -> str:
        if self.device != "auto":
            return self.device
        if pl_module is not None and pl_module.device.type == "cuda":
            return str(pl_module.device)
        return "cpu"

    def _log(self, trainer: pl.Trainer, payload: dict) -> None:
        keys = [k for k, _ in COLUMNS]
        scalars = {f"eval/{k}": float(payload[k]) for k in keys}
        for logger in trainer.loggers:
            logger.log_metrics(scalars, step=trainer.global_step)
            if _is_wandb(logger):
                import wandb

                logger.experiment.summary.update({**scalars, "eval/protocol": self.protocol,
                                                  "eval/threshold": self.threshold})
                columns = ["run", "scene", "protocol", "threshold"] + keys
                row = [payload["run"], payload["scene"], self.protocol, self.threshold] + [payload[k] for k in keys]
                logger.experiment.log({"eval/table": wandb.Table(columns=columns, data=[row])})


def _is_wandb(logger) -> bool:
    try:
        from lightning.pytorch.loggers import WandbLogger
    except ImportError:  # pragma: no cover - lightning always ships it
        return False
    return isinstance(logger, WandbLogger)
