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


def _evaluate(sdf_fn, points: torch.Tensor, chunk: int) -> torch.Tensor:
    flat = points.reshape(-1, 3)
    values = [sdf_fn(c).reshape(-1).float() for c in flat.split(chunk)]
    return torch.cat(values).reshape(points.shape[:-1])


def _cube_points(origin: torch.Tensor, axis: torch.Tensor, stride: int, count: int):
    """Lattice indices origin + k * stride (k < count) per cube origin (P, 3): index arrays (P, c, c, c)
    and their coordinates (P, c, c, c, 3)."""
    k = torch.arange(count, device=origin.device) * stride
    idx = origin[:, None, :] + k[None, :, None]  # (P, c, 3)
    shape = (-1, count, count, count)
    ix = idx[:, :, None, None, 0].expand(shape)
    iy = idx[:, None, :, None, 1].expand(shape)
    iz = idx[:, None, None, :, 2].expand(shape)
    return (ix, iy, iz), torch.stack([axis[ix], axis[iy], axis[iz]], dim=-1)


def _kept(values: torch.Tensor, threshold: float) -> torch.Tensor:
    """(P, m+1, m+1, m+1) corner values -> (P, m, m, m): cubes whose smallest corner |sdf| <= threshold."""
    a = values.abs()
    n = a.shape[1] - 1
    corners = [a[:, i:n + i, j:n + j, k:n + k] for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    return torch.stack(corners).amin(0) <= threshold


def _upsample(values: torch.Tensor, size: int) -> torch.Tensor:
    """Trilinear interpolation of (P, m+1, m+1, m+1) lattice values to (P, size, size, size) points."""
    return torch.nn.functional.interpolate(values[:, None], size=(size,) * 3, mode="trilinear", align_corners=True)[:, 0]


@torch.no_grad()
def sparse_sdf_grid(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    resolution: int,
    bound: float = 1.0,
    chunk: int = 65536,
    device: torch.device | str = "cpu",
    progress: bool = True,
    block: int = 8,
    sub_block: int = 2,
    lipschitz: float = 2.0,
) -> tuple[np.ndarray, float]:
    """The SDF grid of `evaluate_sdf_grid`, exact wherever it has a zero crossing, sign-correct elsewhere.

    Coarse to fine: the SDF is evaluated at the corners of blocks of `block`^3 cells; a block whose
    corners all have |sdf| above `lipschitz` x (half its diagonal) holds no zero crossing (as long as
    |grad sdf| <= lipschitz), so all its points share its corners' sign and it is filled by trilinear
    interpolation of them. Kept blocks are refined to `sub_block`^3 cells the same way, and kept
    sub-blocks are evaluated at every grid point. Marching cubes then gives the dense grid's mesh.
    Returns the grid and the share of grid points evaluated.
    """
    if block % sub_block:
        raise ValueError(f"block ({block}) must be a multiple of sub_block ({sub_block})")
    cells = resolution - 1
    spacing = 2.0 * bound / cells
    nb = -(-cells // block)
    padded = nb * block + 1  # the grid extended past +bound to whole blocks, cropped at the end
    axis = -bound + spacing * torch.arange(padded, device=device, dtype=torch.float32)
    axis[:resolution] = torch.linspace(-bound, bound, resolution, device=device)  # the dense grid's coordinates
    half_diagonal = 0.5 * math.sqrt(3.0) * spacing
    # Level 1: block corners; the whole grid filled by their trilinear interpolation.
    origin = torch.zeros(1, 3, dtype=torch.long, device=device)
    _, points = _cube_points(origin, axis, block, nb + 1)
    corners = _evaluate(sdf_fn, points, chunk)
    grid = _upsample(corners, padded)[0].cpu().numpy()
    exact = np.zeros(grid.shape, dtype=bool)
    exact[::block, ::block, ::block] = True
    grid[::block, ::block, ::block] = corners[0].cpu().numpy()
    kept_blocks = _kept(corners, lipschitz * half_diagonal * block)[0].nonzero() * block  # (P, 3) origins
    axis_np = axis.cpu().numpy()

    def evaluate_points(needed: np.ndarray, desc: str) -> int:
        """Evaluate the SDF at every grid point marked in `needed` that is not exact yet."""
        index = np.nonzero(needed & ~exact)
        for start in tqdm(range(0, len(index[0]), chunk), desc=desc, disable=not progress, leave=False):
            sl = tuple(ix[start:start + chunk] for ix in index)
            pts = torch.from_numpy(np.stack([axis_np[ix] for ix in sl], axis=-1)).to(device)
            grid[sl] = sdf_fn(pts).reshape(-1).float().cpu().numpy()
        exact[index] = True
        return len(index[0])

    def mark(origins: torch.Tensor, stride: int, count: int) -> np.ndarray:
        needed = np.zeros(grid.shape, dtype=bool)
        for part in origins.split(65536):
            (ix, iy, iz), _ = _cube_points(part, axis, stride, count)
            needed[ix.cpu().numpy(), iy.cpu().numpy(), iz.cpu().numpy()] = True
        return needed

    # Level 2: sub-block corners in kept blocks (each point once); each kept block refilled from them.
    m = block // sub_block
    evaluated = corners.numel() + evaluate_points(mark(kept_blocks, sub_block, m + 1), "SDF blocks")
    kept_subs = []
    for origins in kept_blocks.split(max(1, chunk // (block + 1) ** 3)):
        (sx, sy, sz), _ = _cube_points(origins, axis, sub_block, m + 1)
        values = torch.from_numpy(grid[sx.cpu().numpy(), sy.cpu().numpy(), sz.cpu().numpy()]).to(device)
        (ix, iy, iz), _ = _cube_points(origins, axis, 1, block + 1)
        ix, iy, iz = ix.cpu().numpy(), iy.cpu().numpy(), iz.cpu().numpy()
        fill = _upsample(values, block + 1).cpu().numpy()
        keep = ~exact[ix, iy, iz]
        grid[ix[keep], iy[keep], iz[keep]] = fill[keep]
        sub = _kept(values, lipschitz * half_diagonal * sub_block).nonzero()  # (Q, 4): block, i, j, k
        kept_subs.append(origins[sub[:, 0]] + sub[:, 1:] * sub_block)
    # Level 3: every grid point of the kept sub-blocks (each point once).
    kept_subs = torch.cat(kept_subs) if kept_subs else origin[:0]
    evaluated += evaluate_points(mark(kept_subs, 1, sub_block + 1), "SDF cells")
    return np.ascontiguousarray(grid[:resolution, :resolution, :resolution]), evaluated / resolution**3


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
) -> trimesh.Trimesh:
    """Zero level set of the SDF in the normalized frame; triangles face free space (SDF > 0).

    The SDF is evaluated only near the surface (`sparse_sdf_grid`): the mesh of the dense grid
    (`evaluate_sdf_grid`, tests/test_mesh.py), 2.5x (160^3) to 11x (512^3) faster."""
    grid, _ = sparse_sdf_grid(sdf_fn, resolution, bound, chunk, device, progress)
    return marching_cubes_mesh(grid, bound)
