"""Turn rendered tensors into 8-bit pictures, save them, and hand them to whichever loggers are on."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch


def to_uint8(image: torch.Tensor | np.ndarray) -> np.ndarray:
    """(H, W, 3) or (H, W) in [0, 1] -> uint8."""
    if isinstance(image, torch.Tensor):
        image = image.detach().float().cpu().numpy()
    return np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)


def normal_to_rgb(normal: torch.Tensor) -> torch.Tensor:
    """Camera-frame unit normals in [-1, 1] -> colours in [0, 1] (the MonoSDF convention)."""
    return (normal * 0.5 + 0.5).clamp(0.0, 1.0)


def depth_to_rgb(depth: torch.Tensor) -> torch.Tensor:
    """Depth map -> false colour (turbo), scaled to its own 1..99 percentile range."""
    d = depth.detach().float().cpu().numpy()
    lo, hi = np.percentile(d, 1), np.percentile(d, 99)
    norm = np.clip((d - lo) / max(hi - lo, 1e-8), 0, 1)
    coloured = cv2.applyColorMap((norm * 255).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    return torch.from_numpy(coloured.astype(np.float32) / 255.0)


def save_png(path: Path, image: torch.Tensor | np.ndarray) -> None:
    """Write an RGB image in [0, 1] as PNG, creating the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    img = to_uint8(image)
    if img.ndim == 3:
        img = img[..., ::-1]
    cv2.imwrite(str(path), img)


def log_images(loggers, images: dict[str, np.ndarray], step: int) -> None:
    """Send uint8 RGB images to wandb (panels) and TensorBoard; CSV loggers take none."""
    from lightning.pytorch.loggers import TensorBoardLogger, WandbLogger

    for logger in loggers:
        if isinstance(logger, WandbLogger):
            logger.log_image(key="val", images=list(images.values()), caption=list(images.keys()), step=step)
        elif isinstance(logger, TensorBoardLogger):
            for key, img in images.items():
                logger.experiment.add_image(key, img, step, dataformats="HWC")
