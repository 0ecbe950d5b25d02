"""Pixel samplers: which pixels form a training batch, given the step and the run length."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import torch

from ncsdf.data.scene import Scene


class PixelSampler(ABC):
    """Base: draws flat pixel indices (image * H * W + row * W + col) on the sampler's device."""

    def __init__(self, scene: Scene, seed: int = 0) -> None:
        self.num_pixels = scene.num_images * scene.height * scene.width
        self.seed = seed
        self.device = torch.device("cpu")
        valid = None if scene.masks is None else torch.from_numpy(scene.masks.reshape(-1)).nonzero()[:, 0]
        self._valid = valid
        self._generator = torch.Generator(device="cpu").manual_seed(seed)

    def to(self, device: torch.device) -> "PixelSampler":
        """Move index tables and the random generator to `device` (keeps the seed's stream)."""
        device = torch.device(device)
        if device != self.device:
            self.device = device
            if self._valid is not None:
                self._valid = self._valid.to(device)
            self._generator = torch.Generator(device=device).manual_seed(self.seed)
            self._move_tables(device)
        return self

    def _move_tables(self, device: torch.device) -> None:
        """Subclasses move their own index tables."""

    def _uniform(self, n: int) -> torch.Tensor:
        if self._valid is None:
            return torch.randint(0, self.num_pixels, (n,), device=self.device, generator=self._generator)
        pick = torch.randint(0, self._valid.numel(), (n,), device=self.device, generator=self._generator)
        return self._valid[pick]

    @abstractmethod
    def sample(self, n: int, step: int, total_steps: int) -> torch.Tensor:
        """n flat pixel indices for the batch of step `step` of a `total_steps` run."""

    def log_values(self, step: int, total_steps: int) -> dict[str, float]:
        """Scalars worth logging at this step (schedules); none by default."""
        return {}

    def texture_at(self, index: torch.Tensor) -> torch.Tensor | None:
        """Texture intensity in [0, 1] of flat pixel indices, or None for a sampler without texture maps."""
        return None

    def preview(self, max_images: int = 4) -> np.ndarray | None:
        """A uint8 RGB picture of what the sampler prefers, or None when there is nothing to show."""
        return None


class RandomPixelSampler(PixelSampler):
    """Uniform over all (valid) pixels of all images: the random sampling of NeuS / MonoSDF."""

    def sample(self, n: int, step: int, total_steps: int) -> torch.Tensor:
        return self._uniform(n)
