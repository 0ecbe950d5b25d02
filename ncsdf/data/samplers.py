"""Pixel samplers: which pixels form a training batch, given the step and the run length."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import torch

from ncsdf.data.scene import Scene


def rank_seed(seed: int, rank: int) -> int:
    """The pixel-stream seed of distributed rank `rank`: `seed` itself for rank 0 (a single-process run is
    unchanged), else a 32-bit hash of (seed, rank) (torch's CPU generator keeps only 32 bits of a seed), so
    no rank replays another rank's or a nearby seed's stream."""
    if rank == 0:
        return seed
    return int(np.random.SeedSequence([seed, rank]).generate_state(1, dtype=np.uint32)[0])


class PixelSampler(ABC):
    """Base: draws flat pixel indices (image * H * W + row * W + col) on the sampler's device."""

    def __init__(self, scene: Scene, seed: int = 0) -> None:
        self.num_pixels = scene.num_images * scene.height * scene.width
        self.seed = seed
        self.device = torch.device("cpu")
        valid = None if scene.masks is None else torch.from_numpy(scene.masks.reshape(-1)).nonzero()[:, 0]
        self._valid = valid
        self._generator = torch.Generator(device="cpu").manual_seed(seed)
        self.base_seed, self.rank = seed, 0

    def set_rank(self, rank: int) -> "PixelSampler":
        """Give distributed process `rank` its own stream, from `rank_seed(seed, rank)` (rank 0 keeps the
        seed's stream); a no-op when the rank is unchanged."""
        rank = int(rank)
        if rank != self.rank:
            self.rank, self.seed = rank, rank_seed(self.base_seed, rank)
            self._generator = torch.Generator(device=self.device).manual_seed(self.seed)
        return self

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

    def state_dict(self) -> dict:
        """Where the pixel stream stands: its rank, device and generator state (a resumed run draws on from
        there; tests/test_resume.py)."""
        return {"rank": self.rank, "seed": self.seed, "device": str(self.device),
                "generator": self._generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        """Continue the stream `state_dict` saved, on the device it was drawn on."""
        self.to(state["device"])
        self.rank, self.seed = int(state["rank"]), int(state["seed"])
        self._generator = torch.Generator(device=self.device)
        self._generator.set_state(state["generator"])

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
    """Uniform over all (valid) pixels of all images (NeuS), or over the pixels of `images_per_batch` images
    drawn anew each step (MonoSDF draws every batch from one image, which its per-image depth alignment needs)."""

    def __init__(self, scene: Scene, seed: int = 0, images_per_batch: int | None = None) -> None:
        super().__init__(scene, seed)
        if images_per_batch is not None and not 1 <= images_per_batch <= scene.num_images:
            raise ValueError(f"sampler.images_per_batch must be null or in [1, {scene.num_images}], got {images_per_batch}")
        if images_per_batch is not None and scene.masks is not None:
            raise ValueError("sampler.images_per_batch does not support scenes with pixel masks; set it to null")
        self.images_per_batch = images_per_batch
        self.pixels_per_image = scene.height * scene.width
        self.num_images = scene.num_images

    def sample(self, n: int, step: int, total_steps: int) -> torch.Tensor:
        if self.images_per_batch is None:
            return self._uniform(n)
        g, dev = self._generator, self.device
        images = torch.randperm(self.num_images, device=dev, generator=g)[: self.images_per_batch]
        image = images[torch.arange(n, device=dev) % self.images_per_batch]
        pixel = torch.randint(0, self.pixels_per_image, (n,), device=dev, generator=g)
        return image * self.pixels_per_image + pixel
