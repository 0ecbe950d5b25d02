"""SDF evaluation on a regular grid (dense, or only near the surface) and marching cubes (scikit-image)."""

from __future__ import annotations

import math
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


@torch.no_grad()
def sparse_sdf_grid(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    bound: float = 1.0,
    chunk: int = 65536,
    device: torch.device | str = "cpu",
    progress: bool = True,
    block: int = 8,
    lipschitz: float = 2.0,
) -> tuple[np.ndarray, float]:
    """The grid of `evaluate_sdf_grid`, exact wherever marching cubes can see the surface, coarse elsewhere.

    The grid's cells are cut into blocks of `block`^3 cells; the SDF is evaluated at the block corners,
    and a block is evaluated densely unless every corner's |sdf| exceeds `lipschitz` x (half the block
    diagonal): with |grad sdf| <= lipschitz, such a block holds no zero crossing and all its points share
    the corners' sign. Other blocks are filled with their corners' trilinear interpolation (the right sign,
    no crossing), so marching cubes gives the dense grid's mesh. Returns the grid and the share of
    points evaluated.
    """
    axis = torch.linspace(-bound, bound, resolution, device=device)
    cells = resolution - 1
    nb = -(-cells // block)  # blocks per axis; the last may be smaller
    corner_index = torch.clamp(torch.arange(nb + 1, device=device) * block, max=cells)
    ca = axis[corner_index]
    corners = torch.stack(torch.meshgrid(ca, ca, ca, indexing="ij"), dim=-1).reshape(-1, 3)
    corner_sdf = torch.cat([sdf_fn(c).reshape(-1) for c in corners.split(chunk)]).reshape(nb + 1, nb + 1, nb + 1).float()
    # Coarse fill: trilinear interpolation of the corner grid at every fine point (sign-correct off the surface).
    fine_pos = torch.arange(resolution, device=device, dtype=torch.float32)
    block_of = torch.clamp(torch.div(fine_pos, block, rounding_mode="floor").long(), max=nb - 1)
    lo, hi = corner_index[block_of].float(), corner_index[block_of + 1].float()
    frac = (fine_pos - lo) / (hi - lo)
    grid = corner_sdf
    for dim in range(3):  # separable linear interpolation along x, y, z
        g0, g1 = grid.index_select(dim, block_of), grid.index_select(dim, block_of + 1)
        shape = [1, 1, 1]
        shape[dim] = resolution
        grid = g0 + (g1 - g0) * frac.reshape(shape)
    out = grid.cpu().numpy().astype(np.float32)
    spacing = 2.0 * bound / cells
    threshold = lipschitz * 0.5 * math.sqrt(3.0) * block * spacing
    c = corner_sdf.abs()
    corner_min = torch.stack([c[i:i + nb, j:j + nb, k:k + nb] for i in (0, 1) for j in (0, 1) for k in (0, 1)]).amin(0)
    active = (corner_min <= threshold).nonzero().cpu().numpy()
    evaluated = 0
    pending: list[tuple[tuple[slice, slice, slice], torch.Tensor]] = []
    pending_points = 0

    def flush() -> None:
        nonlocal pending_points
        if not pending:
            return
        values = torch.cat([sdf_fn(p).reshape(-1) for p in torch.cat([pts for _, pts in pending]).split(chunk)])
        values = values.float().cpu().numpy()
        start = 0
        for sl, pts in pending:
            shape = (sl[0].stop - sl[0].start, sl[1].stop - sl[1].start, sl[2].stop - sl[2].start)
            out[sl] = values[start:start + pts.shape[0]].reshape(shape)
            start += pts.shape[0]
        pending.clear()
        pending_points = 0

    for bx, by, bz in tqdm(active, desc="SDF blocks", disable=not progress, leave=False):
        sl = tuple(slice(int(b) * block, min(int(b) * block + block, cells) + 1) for b in (bx, by, bz))
        pts = torch.stack(torch.meshgrid(axis[sl[0]], axis[sl[1]], axis[sl[2]], indexing="ij"), dim=-1).reshape(-1, 3)
        pending.append((sl, pts))
        pending_points += pts.shape[0]
        evaluated += pts.shape[0]
        if pending_points >= chunk:
            flush()
    flush()
    return out, (evaluated + corners.shape[0]) / resolution**3


def to_world(mesh: trimesh.Trimesh, scale_mat: np.ndarray) -> trimesh.Trimesh:
    """Map a normalized-frame mesh to metric world by scale_mat, keeping faces toward free space."""
    world = mesh.copy()
    world.apply_transform(np.asarray(scale_mat, dtype=np.float64))  # trimesh flips winding for reflections
    return world


def marching_cubes_mesh(grid: np.ndarray, bound: float = 1.0) -> trimesh.Trimesh:
    """Zero level set of an SDF grid over [-bound, bound]^3; triangles face free space (SDF > 0)."""
    if not (grid.min() < 0.0 < grid.max()):
        raise ValueError(
            f"the SDF has no zero crossing in [-{bound}, {bound}]^3 (range {grid.min():.3g}..{grid.max():.3g}); nothing to extract"
        )
    spacing = 2.0 * bound / (grid.shape[0] - 1)
    # skimage's default 'descent' orients faces toward increasing values, i.e. toward SDF > 0.
    verts, faces, _, _ = measure.marching_cubes(grid, level=0.0, spacing=(spacing,) * 3, gradient_direction="descent")
    verts = verts - bound
    return trimesh.Trimesh(vertices=verts, faces=faces, process=False)


def extract_mesh(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    bound: float = 1.0,
    chunk: int = 65536,
    device: torch.device | str = "cpu",
    progress: bool = True,
    sparse: bool = False,
) -> trimesh.Trimesh:
    """Zero level set of the SDF in the normalized frame; triangles face free space (SDF > 0).

    `sparse` evaluates the SDF only near the surface (`sparse_sdf_grid`): the same mesh, much faster
    at high resolution."""
    if sparse:
        grid, _ = sparse_sdf_grid(sdf_fn, resolution, bound, chunk, device, progress)
    else:
        grid = evaluate_sdf_grid(sdf_fn, resolution, bound, chunk, device, progress)
    return marching_cubes_mesh(grid, bound)
