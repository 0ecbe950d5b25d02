"""Chunked SDF evaluation on a regular grid and marching cubes (scikit-image)."""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
import trimesh
from skimage import measure
from tqdm.auto import tqdm


@torch.no_grad()
def evaluate_sdf_grid(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    bound: float = 1.0,
    chunk: int = 65536,
    device: torch.device | str = "cpu",
    progress: bool = True,
) -> np.ndarray:
    """SDF on a resolution^3 grid spanning [-bound, bound]^3, (R, R, R) float32 indexed [x, y, z]."""
    axis = torch.linspace(-bound, bound, resolution, device=device)
    out = np.empty((resolution, resolution, resolution), dtype=np.float32)
    yz = torch.stack(torch.meshgrid(axis, axis, indexing="ij"), dim=-1).reshape(-1, 2)
    slabs = max(1, chunk // yz.shape[0])
    for start in tqdm(range(0, resolution, slabs), desc="SDF grid", disable=not progress, leave=False):
        xs = axis[start : start + slabs]
        pts = torch.cat([xs.repeat_interleave(yz.shape[0])[:, None], yz.repeat(len(xs), 1)], dim=-1)
        out[start : start + len(xs)] = sdf_fn(pts).reshape(len(xs), resolution, resolution).float().cpu().numpy()
    return out


def to_world(mesh: trimesh.Trimesh, scale_mat: np.ndarray) -> trimesh.Trimesh:
    """Map a normalized-frame mesh to metric world by scale_mat, keeping faces toward free space."""
    world = mesh.copy()
    world.apply_transform(np.asarray(scale_mat, dtype=np.float64))  # trimesh flips winding for reflections
    return world


def extract_mesh(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    bound: float = 1.0,
    chunk: int = 65536,
    device: torch.device | str = "cpu",
    progress: bool = True,
) -> trimesh.Trimesh:
    """Zero level set of the SDF in the normalized frame; triangles face free space (SDF > 0)."""
    grid = evaluate_sdf_grid(sdf_fn, resolution, bound, chunk, device, progress)
    if not (grid.min() < 0.0 < grid.max()):
        raise ValueError(
            f"the SDF has no zero crossing in [-{bound}, {bound}]^3 (range {grid.min():.3g}..{grid.max():.3g}); nothing to extract"
        )
    spacing = 2.0 * bound / (resolution - 1)
    # skimage's default 'descent' orients faces toward increasing values, i.e. toward SDF > 0.
    verts, faces, _, _ = measure.marching_cubes(grid, level=0.0, spacing=(spacing,) * 3, gradient_direction="descent")
    verts = verts - bound
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)
