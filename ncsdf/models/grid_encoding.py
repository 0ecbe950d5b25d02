"""Multi-resolution voxel-grid feature encoding (paper 3.4 / 4.1), pure torch.

Trilinear interpolation is done by gathering the 8 cell corners from one flat parameter table, so
autograd gives exact first and second derivatives (the eikonal loss needs d/dparams of d sdf/dx)
on CPU and GPU alike, which `F.grid_sample` does not (no double backward for 3D).

Storage per level, instant-NGP style: a level whose (res+1)^3 corners fit in `2**log2_hashmap_size`
rows is stored densely (one row per corner, no collisions); a finer level is hashed into that many
rows. A large `log2_hashmap_size` therefore gives pure dense grids.

Autograd differentiates the plain expression; the weighted corner sum's outer products run as broadcast
multiplies (ncsdf/kernels/corner_sum.py: bitwise the same as `torch.bmm`).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ncsdf.kernels.corner_sum import corner_sum

_PRIMES = (1, 2654435761, 805459861)  # instant-NGP spatial hash primes (first one 1: coherent x)
# The cell's 8 corners as (x, y, z) offsets, x-major: the order of the table rows and weights.
CORNER_OFFSETS = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]
_CORNERS = torch.tensor(CORNER_OFFSETS, dtype=torch.long)


def corner_weights(wa: torch.Tensor) -> torch.Tensor:
    """Per-axis factors (..., 3, 2) -> their products for the cell's 8 corners (..., 8), `_CORNERS` order.

    With wa = [1 - frac, frac] these are the trilinear weights; with one axis replaced by [-1, 1], their
    derivative along that axis."""
    return (wa[..., 0, :, None, None] * wa[..., 1, None, :, None] * wa[..., 2, None, None, :]).reshape(*wa.shape[:-2], 8)


def level_resolutions(num_levels: int, min_resolution: int, max_resolution: int) -> list[int]:
    """Cells per axis of each level: a geometric progression from the coarsest to the finest."""
    if num_levels == 1:
        return [int(max_resolution)]
    growth = math.exp((math.log(max_resolution) - math.log(min_resolution)) / (num_levels - 1))
    return [int(round(min_resolution * growth**i)) for i in range(num_levels)]


def corner_rows(base: torch.Tensor, stride: torch.Tensor, corner_offset: torch.Tensor, corner_steps: torch.Tensor,
                primes: torch.Tensor, mask: torch.Tensor, hashed: torch.Tensor, offset: torch.Tensor,
                any_hashed: bool) -> torch.Tensor:
    """Lower cell corners (N, L, 3) -> table rows of the cell's 8 corners (N, L, 8): `MultiResGrid.corner_index`
    with the grid's buffers as arguments."""
    dense = (base * stride).sum(-1)[..., None] + corner_offset  # (N, L, 8)
    if any_hashed:
        h = (base[..., None] + corner_steps) * primes[:, None]  # (N, L, 3, 2)
        h = h[..., 0, :, None, None] ^ h[..., 1, None, :, None] ^ h[..., 2, None, None, :]
        h = h.reshape(*base.shape[:-1], 8) & mask[:, None]
        dense = torch.where(hashed[:, None], h, dense)
    return dense + offset[:, None]


class MultiResGrid(nn.Module):
    """x in [-bound, bound]^3 -> concatenated trilinear features of all levels (..., L * C)."""

    def __init__(
        self,
        num_levels: int = 8,
        features_per_level: int = 4,
        min_resolution: int = 16,
        max_resolution: int = 128,
        log2_hashmap_size: int = 19,
        bound: float = 1.0,
        init_std: float = 1e-4,
    ) -> None:
        super().__init__()
        self.num_levels = num_levels
        self.features_per_level = features_per_level
        self.bound = bound
        self.resolutions = level_resolutions(num_levels, min_resolution, max_resolution)
        table = 2**log2_hashmap_size
        sizes, hashed = [], []
        for res in self.resolutions:
            dense = (res + 1) ** 3
            sizes.append(min(dense, table))
            hashed.append(dense > table)
        offsets = [0]
        for s in sizes:
            offsets.append(offsets[-1] + s)
        self.level_sizes = sizes
        self.level_hashed = hashed
        # Small random init: the grids start near zero, so the decoder's geometric init dominates.
        self.table = nn.Parameter(torch.empty(offsets[-1], features_per_level).uniform_(-init_std, init_std))
        self.register_buffer("_res", torch.tensor(self.resolutions, dtype=torch.float32), persistent=False)
        self.register_buffer("_stride", torch.tensor([[1, r + 1, (r + 1) ** 2] for r in self.resolutions], dtype=torch.long), persistent=False)
        self.register_buffer("_offset", torch.tensor(offsets[:-1], dtype=torch.long), persistent=False)
        self.register_buffer("_hashed", torch.tensor(hashed), persistent=False)
        self.register_buffer("_primes", torch.tensor(_PRIMES, dtype=torch.long), persistent=False)
        self.register_buffer("_corners_t", torch.tensor([0, 1], dtype=torch.long), persistent=False)
        corner_offset = (self._stride @ _CORNERS.T).contiguous()  # (L, 8): row offset of each corner
        self.register_buffer("_corner_offset", corner_offset, persistent=False)
        self.register_buffer("_mask", torch.tensor([s - 1 for s in sizes], dtype=torch.long), persistent=False)
        self._any_hashed = any(hashed)

    @property
    def out_dim(self) -> int:
        return self.num_levels * self.features_per_level

    def cell_sizes(self) -> list[float]:
        """Edge length of one cell per level, in the input frame."""
        return [2.0 * self.bound / r for r in self.resolutions]

    def corner_index(self, base: torch.Tensor) -> torch.Tensor:
        """Lower cell corners (N, L, 3) -> table rows of the cell's 8 corners (N, L, 8)."""
        return corner_rows(base, self._stride, self._corner_offset, self._corners_t, self._primes, self._mask,
                     self._hashed, self._offset, self._any_hashed)

    def cell_positions(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (N, 3) -> the position inside each level's cell, frac in [0, 1] (N, L, 3), which carries the
        gradient w.r.t. x, and the table rows of the cell's 8 corners (N, L, 8)."""
        u = ((x / self.bound).clamp(-1.0, 1.0) + 1.0) * 0.5  # [0, 1]
        pos = u[:, None, :] * self._res[:, None]  # (N, L, 3) in cell units
        base = torch.minimum(pos.detach().floor(), self._res[:, None] - 1.0)
        return pos - base, self.corner_index(base.long())

    def cells(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x (N, 3) -> per-axis linear weights [1 - frac, frac] (N, L, 3, 2), which carry the gradient
        w.r.t. x, and the table rows of each level's 8 cell corners (N, L, 8)."""
        frac, rows = self.cell_positions(x)
        return torch.stack([1.0 - frac, frac], dim=-1), rows

    def corner_values(self, rows: torch.Tensor) -> torch.Tensor:
        """Table rows (N, L, 8) -> their features (N * L, 8, C)."""
        # index_select: measured 2x faster than advanced indexing (forward + double backward) on CPU
        return self.table.index_select(0, rows.reshape(-1)).reshape(-1, 8, self.features_per_level)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape[:-1]
        wa, rows = self.cells(x.reshape(-1, 3))
        w = corner_weights(wa)  # (N, L, 8)
        feat = corner_sum(w.reshape(-1, 1, 8), self.corner_values(rows))  # bmm: beats mul+sum on CPU
        return feat.reshape(*shape, self.out_dim)
