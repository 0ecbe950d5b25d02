"""MeshExport: marching cubes of the trained SDF, written in metric world as mesh.ply."""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path

import lightning as L

from ncsdf.mesh.extract import extract_mesh, to_world

log = logging.getLogger(__name__)


class MeshExport(L.Callback):
    """Writes `<run dir>/mesh.ply` at the end of fit, and `meshes/step_XXXXXX.ply` every k steps."""

    def __init__(self, resolution: int = 512, every_n_steps: int = 0, chunk: int = 65536, filename: str = "mesh.ply") -> None:
        self.resolution = resolution
        self.every_n_steps = every_n_steps
        self.chunk = chunk
        self.filename = filename
        self.last_path: Path | None = None
        self._last_periodic: tuple[int, Path] | None = None  # (step, path) of the latest step_*.ply
        self._train_seconds = 0.0
        self._tick = 0.0

    def on_train_start(self, trainer, pl_module) -> None:
        self._tick = time.perf_counter()

    def _elapsed(self) -> float:
        """Training wall time so far, not counting the exports themselves."""
        now = time.perf_counter()
        self._train_seconds += now - self._tick
        self._tick = now
        return self._train_seconds

    def export(self, trainer: L.Trainer, pl_module: L.LightningModule, path: Path) -> Path:
        train_seconds = self._elapsed()
        scene = trainer.datamodule.scene
        was_training = pl_module.training
        pl_module.eval()
        try:
            mesh = extract_mesh(pl_module.geometry.sdf, self.resolution, chunk=self.chunk, device=pl_module.device)
        finally:
            pl_module.train(was_training)
        path.parent.mkdir(parents=True, exist_ok=True)
        to_world(mesh, scene.scale_mat).export(path)
        info = {"step": trainer.global_step, "train_seconds": round(train_seconds, 2), "resolution": self.resolution}
        path.with_suffix(".json").write_text(json.dumps(info))
        log.info("wrote %s (%d vertices, %d faces)", path, len(mesh.vertices), len(mesh.faces))
        self._tick = time.perf_counter()
        return path

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        step = trainer.global_step
        if self.every_n_steps > 0 and step > 0 and step % self.every_n_steps == 0 and trainer.is_global_zero:
            path = self.export(trainer, pl_module, Path(trainer.default_root_dir) / "meshes" / f"step_{step:06d}.ply")
            self._last_periodic = (step, path)

    def on_fit_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        final = Path(trainer.default_root_dir) / self.filename
        if self._last_periodic is not None and self._last_periodic[0] == trainer.global_step:
            # The weights have not changed since the periodic export of this step: copy, don't re-extract.
            step_path = self._last_periodic[1]
            shutil.copyfile(step_path, final)
            shutil.copyfile(step_path.with_suffix(".json"), final.with_suffix(".json"))
            log.info("wrote %s (copy of %s)", final, step_path.name)
            self.last_path = final
            return
        self.last_path = self.export(trainer, pl_module, final)
