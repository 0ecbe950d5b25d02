"""A coarse grid of SDF values, re-evaluated from the network every few steps, read by the NeuS up-sampling."""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn


class UpsamplingSDFCache(nn.Module):
    """The SDF at the vertices of a `resolution`^3 grid over [-bound, bound]^3, read by trilinear interpolation.

    The up-sampling (`ncsdf.render.volume.hierarchical_z`) only decides where the importance samples go: it takes
    no gradient, and a coarse SDF a few steps old places them about as well. Reading this grid instead of the
    network skips the network's no-grad passes over the coarse samples and the rounds' new ones (about a fifth
    of the default step on 2 CPU cores). The rendered samples, the losses and the mesh still use the network;
    validation's up-sampling reads the grid as training's does.
    The grid is re-evaluated from the network every `refresh_every` training steps (`update`), in chunks of
    `chunk` points; at 40^3 that is 64,000 points, about as many as 6 default steps' up-sampling passes.
    """

    def __init__(self, resolution: int = 40, refresh_every: int = 20, bound: float = 1.0, chunk: int = 32768) -> None:
        super().__init__()
        if resolution < 2 or refresh_every < 1 or bound <= 0 or chunk < 1:
            raise ValueError(
                "system.upsampling_cache: resolution must be >= 2, refresh_every and chunk >= 1 and bound > 0, got "
                f"resolution={resolution}, refresh_every={refresh_every}, bound={bound}, chunk={chunk}")
        self.resolution = resolution
        self.refresh_every = refresh_every
        self.bound = bound
        self.chunk = chunk
        # (1, 1, D, H, W) = values at (z, y, x), the layout grid_sample reads; saved in checkpoints with the step of
        # the last refresh (-1: never), so that a resumed run reads the grid the uninterrupted run read
        self.register_buffer("values", torch.zeros(1, 1, resolution, resolution, resolution))
        self.register_buffer("refresh_step", torch.tensor(-1, dtype=torch.long))
        self._refresh_step = -1  # the buffer's value on the host: read every step, without a device sync on a GPU
        self.register_load_state_dict_post_hook(UpsamplingSDFCache._read_refresh_step)

    @staticmethod
    def _read_refresh_step(module: UpsamplingSDFCache, incompatible_keys) -> None:
        """After a checkpoint is loaded: the host copy of the refresh step from the loaded buffer."""
        module._refresh_step = int(module.refresh_step)

    def _load_from_state_dict(self, state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                              error_msgs) -> None:
        """A state dict without the grid (a run saved before the grid was part of checkpoints) loads too: the cache
        stays empty and refills on its first use, as it did for such runs."""
        super()._load_from_state_dict(state_dict, prefix, local_metadata, strict, missing_keys, unexpected_keys,
                                      error_msgs)
        for name in ("values", "refresh_step"):
            if prefix + name in missing_keys:
                missing_keys.remove(prefix + name)

    def _set_refresh_step(self, step: int) -> None:
        self._refresh_step = int(step)
        self.refresh_step.fill_(self._refresh_step)

    @property
    def filled(self) -> bool:
        return self._refresh_step >= 0

    @property
    def refreshed_at(self) -> int | None:
        """The training step of the last `update` that refreshed (None: never)."""
        return self._refresh_step if self.filled else None

    def vertices(self) -> torch.Tensor:
        """The grid's vertices (resolution^3, 3), x fastest, in the order of `values`."""
        axis = torch.linspace(-self.bound, self.bound, self.resolution, device=self.values.device)
        z, y, x = torch.meshgrid(axis, axis, axis, indexing="ij")
        return torch.stack([x, y, z], dim=-1).reshape(-1, 3)

    @torch.no_grad()
    def refresh(self, sdf_fn: Callable[[torch.Tensor], torch.Tensor]) -> None:
        """Re-evaluate every vertex with `sdf_fn` ((N, 3) -> (N, 1))."""
        values = torch.cat([sdf_fn(part)[..., 0].float() for part in self.vertices().split(self.chunk)])
        self.values.copy_(values.reshape(self.values.shape))
        self._set_refresh_step(max(self._refresh_step, 0))

    def update(self, step: int, sdf_fn: Callable[[torch.Tensor], torch.Tensor]) -> bool:
        """Refresh when the grid is empty (the first step, a fit from a checkpoint without the grid) and at every
        multiple of `refresh_every` (once per step, also where several batches share a step); True when it
        refreshed. A run resumed from a checkpoint reads the saved grid until the next multiple, as the
        uninterrupted run does."""
        if self.filled and (step % self.refresh_every != 0 or step == self.refreshed_at):
            return False
        self.refresh(sdf_fn)
        self._set_refresh_step(step)
        return True

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The cached SDF at points x (..., 3) -> (..., 1); points outside the box read its border."""
        if not self.filled:
            raise RuntimeError("UpsamplingSDFCache read before its first refresh: call update(step, sdf_fn) first")
        grid = (x.detach() / self.bound).reshape(1, -1, 1, 1, 3).to(self.values.dtype)
        out = F.grid_sample(self.values, grid, mode="bilinear", padding_mode="border", align_corners=True)
        return out.reshape(*x.shape[:-1], 1).to(x.dtype)
