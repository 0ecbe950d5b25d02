"""Informative pixel sampling (paper 3.3): Canny texture maps and a coarse-to-fine r / l_i schedule.

Texture intensity of a pixel = local density of Canny edges (edge map blurred by a Gaussian), scaled
so that the densest pixel of the whole scene is 1: l_i in [0, 1] then means "at least this fraction
of the scene's richest texture". Maps are computed once per (images, parameters) and cached as .npy.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import torch

from ncsdf.data.samplers import PixelSampler
from ncsdf.data.scene import Scene

log = logging.getLogger(__name__)


def texture_maps(images: np.ndarray, low: float, high: float, blur_sigma: float) -> np.ndarray:
    """(N, H, W, 3) float [0, 1] -> (N, H, W) float32 texture intensity in [0, 1]."""
    grey = [cv2.cvtColor(np.clip(np.round(im * 255.0), 0, 255).astype(np.uint8), cv2.COLOR_RGB2GRAY) for im in images]
    maps = []
    for g in grey:
        edges = cv2.Canny(g, low, high).astype(np.float32) / 255.0
        if blur_sigma > 0:
            edges = cv2.GaussianBlur(edges, (0, 0), blur_sigma, borderType=cv2.BORDER_REFLECT)
        maps.append(edges)
    maps = np.stack(maps).astype(np.float32)
    peak = float(maps.max())
    return maps / peak if peak > 0 else maps


def cached_texture_maps(images: np.ndarray, low: float, high: float, blur_sigma: float, cache_dir: str | None) -> np.ndarray:
    """`texture_maps`, memoised on disk under cache_dir keyed by a hash of the images and parameters."""
    if not cache_dir:  # float16 either way, so cached and fresh runs sample identically
        return texture_maps(images, low, high, blur_sigma).astype(np.float16)
    h = hashlib.sha1(np.ascontiguousarray(images, dtype=np.float32).tobytes())
    h.update(repr((images.shape, float(low), float(high), float(blur_sigma), "v1")).encode())
    path = Path(cache_dir).expanduser() / f"texture_{h.hexdigest()[:20]}.npy"
    if path.is_file():
        maps = np.load(path)
        if maps.shape == images.shape[:3]:
            return maps
    maps = texture_maps(images, low, high, blur_sigma).astype(np.float16)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}.npy")  # DDP ranks may build the same maps at once
        np.save(tmp, maps)
        tmp.replace(path)
    except OSError as exc:  # a read-only cache is not an error, just slower next time
        log.warning("could not cache texture maps at %s: %s", path, exc)
    return maps


class PiecewiseLinear:
    """Value at a step, linear between (steps[i], values[i]) knots and constant outside."""

    def __init__(self, steps: Sequence[float], values: Sequence[float]) -> None:
        if len(steps) != len(values) or len(steps) == 0:
            raise ValueError(f"schedule needs as many steps as values, got {len(steps)} and {len(values)}")
        if any(b < a for a, b in zip(steps, steps[1:])):
            raise ValueError(f"schedule steps must be non-decreasing, got {list(steps)}")
        self.steps = [float(s) for s in steps]
        self.values = [float(v) for v in values]

    def __call__(self, step: float) -> float:
        return float(np.interp(step, self.steps, self.values))


class InformativePixelSampler(PixelSampler):
    """r * N pixels uniformly from {texture >= l_i}, (1 - r) * N uniformly from all (valid) pixels.

    Schedule knots are fractions of the run length (so one config serves every schedule length).
    """

    def __init__(
        self,
        scene: Scene,
        seed: int = 0,
        milestones: Sequence[float] = (0.0, 0.25, 0.75),
        ratio: Sequence[float] = (0.0, 0.0, 0.3),
        threshold: Sequence[float] = (0.2, 0.2, 0.4),
        canny_low: float = 50.0,
        canny_high: float = 150.0,
        blur_sigma: float = 2.0,
        cache_dir: str | None = "~/.cache/ncsdf/texture",
    ) -> None:
        super().__init__(scene, seed)
        self.milestones = [float(m) for m in milestones]
        PiecewiseLinear(self.milestones, ratio), PiecewiseLinear(self.milestones, threshold)  # validate now
        self.ratio_values, self.threshold_values = list(ratio), list(threshold)
        self._schedules: tuple[int, PiecewiseLinear, PiecewiseLinear] | None = None
        self.images = scene.images
        self.texture = cached_texture_maps(scene.images, canny_low, canny_high, blur_sigma, cache_dir).astype(np.float32)
        flat = self.texture.reshape(-1)
        keep = flat > 0
        if scene.masks is not None:
            keep &= scene.masks.reshape(-1)
        candidates = np.nonzero(keep)[0]
        order = np.argsort(-flat[candidates], kind="stable")
        # Pixels with texture > 0, most textured first: {texture >= l} is a prefix of this table.
        self._ranked = torch.from_numpy(candidates[order].astype(np.int64))
        self._ranked_values = flat[candidates[order]]
        self._warned_empty = False
        self._flat_texture = torch.from_numpy(np.ascontiguousarray(flat))

    def _move_tables(self, device: torch.device) -> None:
        self._ranked = self._ranked.to(device)
        self._flat_texture = self._flat_texture.to(device)

    def _schedule(self, total_steps: int) -> tuple[PiecewiseLinear, PiecewiseLinear]:
        """(r, l_i) as functions of the step, knots at `milestones * total_steps`."""
        if self._schedules is None or self._schedules[0] != total_steps:
            knots = [m * total_steps for m in self.milestones]
            self._schedules = (total_steps, PiecewiseLinear(knots, self.ratio_values),
                               PiecewiseLinear(knots, self.threshold_values))
        return self._schedules[1], self._schedules[2]

    def texture_at(self, index: torch.Tensor) -> torch.Tensor:
        """Texture intensity in [0, 1] of flat pixel indices (for texture-gated normal compensation)."""
        return self._flat_texture[index]

    def ratio(self, step: int, total_steps: int) -> float:
        return min(max(self._schedule(total_steps)[0](step), 0.0), 1.0)

    def threshold(self, step: int, total_steps: int) -> float:
        return self._schedule(total_steps)[1](step)

    def informative_count(self, threshold: float) -> int:
        """How many (valid) pixels have texture intensity >= threshold (threshold > 0)."""
        return int(np.searchsorted(-self._ranked_values, -threshold, side="right"))

    def sample(self, n: int, step: int, total_steps: int) -> torch.Tensor:
        r, level = self.ratio(step, total_steps), self.threshold(step, total_steps)
        n_info = int(round(r * n))
        count = self.informative_count(level) if level > 0 else 0
        if n_info == 0 or count == 0:
            if n_info > 0 and not self._warned_empty:
                log.warning("no pixel has texture intensity >= %.3f; sampling uniformly", level)
                self._warned_empty = True
            return self._uniform(n)
        pick = torch.randint(0, count, (n_info,), device=self.device, generator=self._generator)
        return torch.cat([self._ranked[pick], self._uniform(n - n_info)])

    def log_values(self, step: int, total_steps: int) -> dict[str, float]:
        return {"ips_ratio": self.ratio(step, total_steps), "ips_threshold": self.threshold(step, total_steps)}

    def preview(self, max_images: int = 4, progress: float = 1.0) -> np.ndarray:
        """uint8 (rows*H, 3*W, 3): image | texture map | pixels >= l_i at `progress` (default: the end)."""
        level = PiecewiseLinear(self.milestones, self.threshold_values)(progress)
        idx = np.linspace(0, len(self.images) - 1, num=min(max_images, len(self.images))).round().astype(int)
        rows = []
        for i in idx:
            tex = self.texture[i]
            heat = cv2.applyColorMap(np.clip(tex * 255, 0, 255).astype(np.uint8), cv2.COLORMAP_INFERNO)[..., ::-1]
            chosen = np.where((tex >= level)[..., None], self.images[i] * 255, self.images[i] * 60)
            rows.append(np.concatenate([self.images[i] * 255, heat, chosen], axis=1))
        return np.clip(np.concatenate(rows, axis=0), 0, 255).astype(np.uint8)

