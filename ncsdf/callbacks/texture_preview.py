"""TexturePreview: show the informative sampler's texture maps once, at the start of fit."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L

from ncsdf.utils.images import log_images

log = logging.getLogger(__name__)


class TexturePreview(L.Callback):
    """Writes `<run dir>/texture_preview.png` and logs it as an image, if the sampler has `preview()`."""

    def __init__(self, max_images: int = 4, filename: str = "texture_preview.png") -> None:
        self.max_images = max_images
        self.filename = filename

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        sampler = getattr(getattr(trainer, "datamodule", None), "sampler", None)  # set up before fit start
        if not trainer.is_global_zero or not hasattr(sampler, "preview"):
            return
        image = sampler.preview(self.max_images)
        path = sampler.save_preview(Path(trainer.default_root_dir) / self.filename, self.max_images)
        log_images(trainer.loggers, {"texture_map": image}, trainer.global_step)
        log.info("wrote %s", path)
