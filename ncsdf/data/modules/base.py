"""The base DataModule: all training pixels in tensors on the training device, ray batches drawn by
a pixel sampler each step, whole images for validation (docs/conventions.md for frames and pixels)."""

from __future__ import annotations

from abc import abstractmethod
from typing import Callable, Sequence

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from ncsdf.data.samplers import PixelSampler
from ncsdf.data.scene import Scene, SceneError
from ncsdf.render.rays import camera_rays
from ncsdf.utils.per_rank import gather_per_rank, own_state


class _StepDataset(Dataset):
    """One item per optimisation step; the actual rays are drawn on the device after transfer."""

    def __init__(self, num_steps: int) -> None:
        self.num_steps = num_steps

    def __len__(self) -> int:
        return self.num_steps

    def __getitem__(self, step: int) -> torch.Tensor:
        return torch.tensor(step)


class _ViewDataset(Dataset):
    """Whole validation images as ray bundles."""

    def __init__(self, bank: "PixelBank", views: Sequence[int]) -> None:
        self.bank, self.views = bank, list(views)

    def __len__(self) -> int:
        return len(self.views)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.bank.image_rays(self.views[i])


class PixelBank:
    """Flat per-pixel tensors of a Scene plus per-image cameras; turns pixel indices into rays."""

    def __init__(self, scene: Scene) -> None:
        self.height, self.width, self.num_images = scene.height, scene.width, scene.num_images
        self.rgb = torch.from_numpy(np.ascontiguousarray(scene.images.reshape(-1, 3), dtype=np.float32))
        self.normal = torch.from_numpy(np.ascontiguousarray(scene.normals.reshape(-1, 3), dtype=np.float32))
        self.depth = None if scene.depths is None else torch.from_numpy(
            np.ascontiguousarray(scene.depths.reshape(-1), dtype=np.float32))
        self.K = torch.from_numpy(scene.K.astype(np.float32))
        self.c2w = torch.from_numpy(scene.c2w.astype(np.float32))
        self.device = torch.device("cpu")

    def to(self, device: torch.device) -> "PixelBank":
        device = torch.device(device)
        if device != self.device:
            for name in ("rgb", "normal", "depth", "K", "c2w"):
                if getattr(self, name) is not None:
                    setattr(self, name, getattr(self, name).to(device))
            self.device = device
        return self

    def rays(self, index: torch.Tensor) -> dict[str, torch.Tensor]:
        """Rays and supervision for flat pixel indices: the image of each ray, its pixel (u, v), and the
        monocular depth prior where the scene has one."""
        hw = self.height * self.width
        image = torch.div(index, hw, rounding_mode="floor")
        pixel = index - image * hw
        v = torch.div(pixel, self.width, rounding_mode="floor")
        u = pixel - v * self.width
        c2w = self.c2w[image]
        rays_o, rays_d = camera_rays(u.float(), v.float(), self.K[image], c2w)
        out = {
            "rays_o": rays_o,
            "rays_d": rays_d,
            "rgb": self.rgb[index],
            "normal": self.normal[index],
            "rotation": c2w[:, :3, :3],
            "image": image,
            "uv": torch.stack([u, v], dim=-1).float(),
        }
        if self.depth is not None:
            out["depth"] = self.depth[index]
        return out

    def image_rays(self, i: int) -> dict[str, torch.Tensor]:
        """Rays of a whole image i, row-major, on the bank's device."""
        hw = self.height * self.width
        index = torch.arange(i * hw, (i + 1) * hw, device=self.device)
        out = self.rays(index)
        out["height"] = torch.tensor(self.height)
        out["width"] = torch.tensor(self.width)
        return out


class SceneDataModule(L.LightningDataModule):
    """Shared base of every dataset: subclasses only implement `load_scene()`.

    `sampler` builds the pixel sampler from the loaded scene (a Hydra partial, `conf/sampler/`). The
    run length is the trainer's `max_steps`, read when batches are drawn. `load_depth` (set by the
    `depth` group): read the scene's monocular depth priors and require them; when false, depth files
    are neither read nor checked.
    """

    #: where a subclass's depth priors live, named in the error when `load_depth` finds none
    DEPTH_FILES = "a monocular depth prior per image"

    def __init__(
        self,
        sampler: Callable[[Scene], PixelSampler],
        rays_per_batch: int = 512,
        val_views: Sequence[int] | int = 2,
        load_depth: bool = False,
    ) -> None:
        super().__init__()
        self.load_depth = load_depth
        self.sampler_factory = sampler
        self.rays_per_batch = rays_per_batch
        self.val_views_spec = val_views
        self.scene: Scene | None = None
        self.bank: PixelBank | None = None
        self.sampler: PixelSampler | None = None

    @abstractmethod
    def load_scene(self) -> Scene:
        """Read or build the scene (validated)."""

    def setup(self, stage: str | None = None) -> None:
        if self.scene is None:
            scene = self.load_scene()
            if not self.load_depth:
                scene.depths = None
            elif scene.depths is None:
                raise SceneError(f"{scene.root or scene.name}: depth=on (system.lambda_d > 0) needs {self.DEPTH_FILES}, "
                                 "and this scene has none; use depth=off or add the depth priors")
            self.scene = scene
            self.bank = PixelBank(self.scene)
            self.sampler = self.sampler_factory(self.scene)

    def state_dict(self) -> dict:
        """Every rank's pixel-sampler stream, saved in every checkpoint (Lightning calls this on every rank)."""
        return {} if self.sampler is None else {"samplers": gather_per_rank(self.sampler.state_dict())}

    def load_state_dict(self, state: dict) -> None:
        """Restore this rank's pixel-sampler stream from a checkpoint (after `setup`, as Lightning restores)."""
        own = own_state(state.get("samplers", []))
        if own is not None:
            self.setup("fit")
            self.sampler.load_state_dict(own)

    @property
    def val_views(self) -> list[int]:
        spec = self.val_views_spec
        n = self.scene.num_images
        if isinstance(spec, int):
            return sorted({int(round(x)) for x in np.linspace(0, n - 1, num=max(spec, 1))})
        return [int(i) for i in spec if 0 <= int(i) < n]

    def train_dataloader(self) -> DataLoader:
        return DataLoader(_StepDataset(self.trainer.max_steps), batch_size=None, shuffle=False)

    def val_dataloader(self) -> DataLoader:
        # its own generator: making an iterator draws a seed, which must not move the training's random stream (a run
        # resumed from a checkpoint written at a validation step would otherwise miss that draw)
        return DataLoader(_ViewDataset(self.bank, self.val_views), batch_size=None, shuffle=False,
                          generator=torch.Generator())

    def on_after_batch_transfer(self, batch, dataloader_idx: int):
        """Training batches arrive as a step number; draw that step's rays on the device. Under DDP every
        rank draws its own `rays_per_batch` rays from its own stream (`PixelSampler.set_rank`)."""
        if self.trainer is not None and self.trainer.training and isinstance(batch, torch.Tensor):
            self.sampler.set_rank(self.trainer.global_rank)
            return self.training_batch(self.trainer.global_step, self.trainer.max_steps, batch.device)
        return batch

    def training_batch(self, step: int, total_steps: int, device: torch.device | str = "cpu") -> dict:
        """The rays of training step `step` of `total_steps` on `device`, plus `texture` when the sampler
        has texture maps and `sampler_log`, the sampler's schedule values to log."""
        self.bank.to(device)
        self.sampler.to(device)
        index = self.sampler.sample(self.rays_per_batch, step, total_steps)
        out = self.bank.rays(index)
        texture = self.sampler.texture_at(index)
        if texture is not None:
            out["texture"] = texture
        out["sampler_log"] = self.sampler.log_values(step, total_steps)
        out["views"] = self.bank  # every training image and camera, by reference (NeuRIS's prior check)
        return out
