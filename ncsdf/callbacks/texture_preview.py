"""TexturePreview: show the pixel sampler's preference (IPS texture maps) once, at the start of fit."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import lightning as L

from ncsdf.run_dir import TEXTURE_PREVIEW
from ncsdf.utils.images import log_images

log = logging.getLogger(__name__)


class TexturePreview(L.Callback):
    """Writes `<run dir>/texture_preview.png` and logs it, for samplers that have a preview."""

    def __init__(self, max_images: int = 4) -> None:
        self.max_images = max_images

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        image = trainer.datamodule.sampler.preview(self.max_images)  # the datamodule is set up by now
        if image is None:
            return
        path = Path(trainer.default_root_dir) / TEXTURE_PREVIEW
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), image[..., ::-1])
        log_images(trainer.loggers, {"texture_map": image}, trainer.global_step)
        log.info("wrote %s", path)
