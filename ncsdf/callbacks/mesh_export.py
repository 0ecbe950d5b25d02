"""MeshExport: marching cubes of the trained SDF, written in metric world, then the run's evaluation."""

from __future__ import annotations

import logging
import shutil
import time
from pathlib import Path

import lightning as L
import trimesh

from ncsdf import run_dir as rd
from ncsdf.eval.score import Evaluate
from ncsdf.mesh.extract import extract_mesh, to_world

log = logging.getLogger(__name__)


class MeshExport(L.Callback):
    """Writes `<run dir>/mesh.ply` at the end of fit and `meshes/step_XXXXXX.ply` every k steps (each
    with a JSON sidecar: step, training seconds, resolution), and hands the final mesh to `evaluate`
    (the `eval` config group; null skips evaluation)."""

    def __init__(self, resolution: int = 160, every_n_steps: int = 0, chunk: int = 65536,
                 evaluate: Evaluate | None = None) -> None:
        self.resolution = resolution
        self.every_n_steps = every_n_steps
        self.chunk = chunk
        self.evaluate = evaluate
        self._last_periodic: tuple[int, trimesh.Trimesh, Path] | None = None  # latest step_*.ply
        self._train_seconds = 0.0
        self._tick = 0.0

    def on_train_start(self, trainer, pl_module) -> None:
        self._tick = time.perf_counter()

    def state_dict(self) -> dict:
        """The training seconds so far, so that a resumed run's mesh sidecars count the interrupted part too."""
        return {"train_seconds": self._elapsed()}

    def load_state_dict(self, state_dict: dict) -> None:
        self._train_seconds = float(state_dict.get("train_seconds", 0.0))

    def _elapsed(self) -> float:
        """Training wall time so far, not counting the exports themselves."""
        now = time.perf_counter()
        self._train_seconds += now - self._tick
        self._tick = now
        return self._train_seconds

    def export(self, trainer: L.Trainer, pl_module: L.LightningModule, path: Path) -> trimesh.Trimesh:
        """Extract, write `path` and its sidecar; returns the mesh as written."""
        train_seconds = self._elapsed()
        scene = trainer.datamodule.scene
        was_training = pl_module.training
        pl_module.eval()
        try:
            mesh = extract_mesh(pl_module.geometry.sdf, self.resolution, chunk=self.chunk, device=pl_module.device)
        finally:
            pl_module.train(was_training)
        info = {"step": trainer.global_step, "train_seconds": round(train_seconds, 2), "resolution": self.resolution}
        written = rd.write_mesh(to_world(mesh, scene.scale_mat), path, info)
        log.info("wrote %s (%d vertices, %d faces)", path, len(mesh.vertices), len(mesh.faces))
        self._tick = time.perf_counter()
        return written

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        step = trainer.global_step
        if self.every_n_steps > 0 and step > 0 and step % self.every_n_steps == 0 and trainer.is_global_zero:
            path = rd.periodic_mesh_path(Path(trainer.default_root_dir), step)
            self._last_periodic = (step, self.export(trainer, pl_module, path), path)

    def on_fit_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        run_dir = Path(trainer.default_root_dir)
        final = run_dir / rd.MESH
        if self._last_periodic is not None and self._last_periodic[0] == trainer.global_step:
            # The weights have not changed since the periodic export of this step: copy, don't re-extract.
            _, mesh, step_path = self._last_periodic
            shutil.copyfile(step_path, final)
            shutil.copyfile(rd.mesh_info_path(step_path), rd.mesh_info_path(final))
            log.info("wrote %s (copy of %s)", final, step_path.name)
        else:
            mesh = self.export(trainer, pl_module, final)
        if self.evaluate is not None:
            self.evaluate(mesh, trainer.datamodule.scene, run_dir, final, str(pl_module.device),
                          trainer.loggers, trainer.global_step, metrics_path=run_dir / rd.METRICS)
