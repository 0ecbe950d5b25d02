"""One home for a run directory: the name of every file a run writes, the overwrite guard, and
loading a finished run back into config + system + datamodule (for benchmarks and analysis).

    run = load_run(Path("outputs/2026-01-01/12-00-00-000000"))
    run.system, run.datamodule.scene, run.config
X
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import numpy as np
import torch
import trimesh
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from ncsdf.data.scene import SceneError

CONFIG = "config_resolved.yaml"
CHECKPOINTS = "checkpoints"
LAST_CHECKPOINT = "last.ckpt"
MESH = "mesh.ply"
MESHES = "meshes"  # periodic exports: meshes/step_XXXXXX.ply
METRICS = "metrics.json"
VALIDATION = "val"
TEXTURE_PREVIEW = "texture_preview.png"
INTERRUPTED = "interrupted.json"  # a signal stopped the run: its step and the signal
# Files whose presence means a run already used the directory.
FINISHED_MARKERS = (MESH, METRICS, CHECKPOINTS)


def mesh_info_path(mesh_path: Path) -> Path:
    """The JSON sidecar of an exported mesh (step, training seconds, resolution)."""
    return Path(mesh_path).with_suffix(".json")


def periodic_mesh_path(run_dir: Path, step: int) -> Path:
    return Path(run_dir) / MESHES / f"step_{step:06d}.ply"


def checkpoint_path(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINTS / LAST_CHECKPOINT


def fscore(run_dir: Path) -> float | None:
    """The F-score the run's evaluation wrote (nan for an evaluation that failed), None without metrics.json."""
    path = Path(run_dir) / METRICS
    return float(json.loads(path.read_text()).get("fscore", float("nan"))) if path.is_file() else None


def write_interrupted(run_dir: Path, step: int, signal_name: str) -> None:
    """Record that `signal_name` stopped the run after `step` (its checkpoint holds that step)."""
    (Path(run_dir) / INTERRUPTED).write_text(json.dumps({"step": int(step), "signal": signal_name}))


def unfinished(run_dir: Path) -> str | None:
    """How an unfinished run stopped ("stopped by SIGTERM at step 638", "stopped at its last checkpoint"), or None
    when the directory holds no checkpoint without a final mesh."""
    run_dir = Path(run_dir)
    if (run_dir / MESH).exists() or not checkpoint_path(run_dir).is_file():
        return None
    marker = run_dir / INTERRUPTED
    if marker.is_file():
        info = json.loads(marker.read_text())
        return f"stopped by {info['signal']} at step {info['step']}"
    return "stopped at its last checkpoint (killed?)"


def refuse_to_overwrite(run_dir: Path, resuming: bool) -> None:
    """A run never overwrites an earlier run's outputs; an unfinished one says how to resume it."""
    if resuming:
        return
    stopped = unfinished(run_dir)
    if stopped:
        raise SceneError(
            f"{run_dir}: holds an unfinished run ({stopped}); resume it with ckpt_path=auto and "
            f"hydra.run.dir={run_dir} (the same overrides otherwise), or choose another hydra.run.dir"
        )
    taken = [m for m in FINISHED_MARKERS if (Path(run_dir) / m).exists()]
    if taken:
        raise SceneError(
            f"{run_dir}: already holds the outputs of an earlier run ({', '.join(taken)}); "
            "choose another hydra.run.dir or resume with ckpt_path=<run>/checkpoints/last.ckpt"
        )


def write_mesh(mesh: trimesh.Trimesh, path: Path, info: dict) -> trimesh.Trimesh:
    """Write `mesh` (PLY) and its JSON sidecar; returns the mesh exactly as the file holds it (PLY
    stores float32 vertices), so scoring it in memory equals scoring the file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    mesh_info_path(path).write_text(json.dumps(info))
    stored = np.asarray(mesh.vertices, dtype=np.float32).astype(np.float64)
    return trimesh.Trimesh(vertices=stored, faces=np.asarray(mesh.faces), process=False)


def exported_meshes(run_dir: Path) -> list[tuple[dict, Path]]:
    """(sidecar info, path) of every mesh a run exported (periodic ones, then the final), one per step."""
    run_dir = Path(run_dir)
    found: dict[int, tuple[dict, Path]] = {}
    for ply in sorted((run_dir / MESHES).glob("step_*.ply")) + [run_dir / MESH]:
        info_path = mesh_info_path(ply)
        if ply.is_file() and info_path.is_file():
            info = json.loads(info_path.read_text())
            found.setdefault(int(info["step"]), (info, ply))
    return [found[k] for k in sorted(found)]


@dataclass
class LoadedRun:
    """A finished run: its resolved config, the trained system (eval mode) and its set-up datamodule."""

    path: Path
    config: DictConfig
    system: L.LightningModule
    datamodule: L.LightningDataModule

    @property
    def scene(self):
        return self.datamodule.scene

    @property
    def eval_settings(self):
        """The run's evaluation settings (its `eval` config group)."""
        if self.config.get("eval") is None:
            raise SceneError(f"{self.path / CONFIG}: the run has no evaluation settings (eval was removed)")
        return instantiate(self.config.eval.settings)

    def evaluate(self, mesh: trimesh.Trimesh):
        """Evaluate a metric-world mesh of this run with the run's own protocol: the full EvalResult
        (metrics, point sets, distances) for analysis scripts."""
        from ncsdf.eval.io import load_mesh
        from ncsdf.eval.protocols import evaluate_meshes
        from ncsdf.eval.score import scene_cameras

        settings = self.eval_settings
        gt = load_mesh(self.scene.gt_mesh_path, need_faces=settings.gt_needs_faces())
        return evaluate_meshes(mesh, gt, settings, scene_cameras(self.scene, settings))


def load_config(run_dir: Path) -> DictConfig:
    path = Path(run_dir) / CONFIG
    if not path.is_file():
        raise SceneError(f"{path}: missing; not a run directory written by launch.py")
    return OmegaConf.load(path)


def load_run(run_dir: Path, checkpoint: Path | None = None, load_weights: bool = True) -> LoadedRun:
    """Rebuild a run from `config_resolved.yaml` and (unless `load_weights=False`) its last checkpoint."""
    run_dir = Path(run_dir)
    cfg = load_config(run_dir)
    system = instantiate(cfg.system)
    if load_weights:
        ckpt = Path(checkpoint) if checkpoint is not None else checkpoint_path(run_dir)
        if not ckpt.is_file():
            raise SceneError(f"{ckpt}: missing checkpoint")
        state = torch.load(ckpt, map_location="cpu", weights_only=False)["state_dict"]
        system.load_state_dict(state)
    system.eval()
    datamodule = instantiate(cfg.dataset)
    datamodule.setup("fit")
    return LoadedRun(run_dir, cfg, system, datamodule)
