"""The two point sets the metrics compare: down-sampled mesh vertices, or area-uniform samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ncsdf.eval.io import MeshEvalError

POINT_SETS = ("vertices", "surface")


@dataclass
class PointSet:
    """Points (N, 3) float64 with unit normals (N, 3) (zero where undefined)."""

    points: np.ndarray
    normals: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def subset(self, keep: np.ndarray) -> "PointSet":
        return PointSet(self.points[keep], self.normals[keep])


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def voxel_downsample(points: np.ndarray, voxel_size: float, normals: np.ndarray | None = None):
    """One centroid per occupied voxel, as Open3D's `voxel_down_sample`.

    The grid is anchored at the cloud's minimum bound minus half a voxel; a point's voxel is
    floor((p - anchor) / voxel_size). Normals (if given) are averaged and re-normalised.
    Output order follows the sorted voxel index (x slowest). Returns (points, normals or None).
    """
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be positive, got {voxel_size}")
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        return points.reshape(0, 3), None if normals is None else np.zeros((0, 3))
    anchor = points.min(0) - 0.5 * voxel_size
    idx = np.floor((points - anchor) / voxel_size).astype(np.int64)
    dims = idx.max(0) + 1
    if np.prod(dims.astype(np.float64)) < 2**62:
        key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    else:  # astronomically sparse grid: fall back to row-unique
        _, inverse, counts = np.unique(idx, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    m = len(counts)
    out = np.stack([np.bincount(inverse, points[:, k], minlength=m) for k in range(3)], 1) / counts[:, None]
    out_n = None
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        out_n = _unit(np.stack([np.bincount(inverse, normals[:, k], minlength=m) for k in range(3)], 1))
    return out, out_n


def vertex_points(mesh: trimesh.Trimesh, voxel_size: float = 0.02) -> PointSet:
    """Mesh vertices voxel-down-sampled (Atlas / MonoSDF protocol), with averaged vertex normals."""
    normals = np.asarray(mesh.vertex_normals, dtype=np.float64) if len(mesh.faces) else np.zeros_like(mesh.vertices)
    pts, nrm = voxel_downsample(np.asarray(mesh.vertices, dtype=np.float64), voxel_size, normals)
    return PointSet(pts, nrm)


def surface_points(mesh: trimesh.Trimesh, count: int = 200_000, seed: int = 0) -> PointSet:
    """`count` points uniform by area on the triangles (seeded), with their face normals."""
    if len(mesh.faces) == 0:
        raise MeshEvalError("surface point set needs a mesh with faces")
    tri = np.asarray(mesh.vertices, dtype=np.float64)[mesh.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    total = area.sum()
    if not total > 0:
        raise MeshEvalError("surface point set needs a mesh with non-zero area")
    rng = np.random.default_rng(seed)
    face = np.searchsorted(np.cumsum(area), rng.random(count) * total, side="right")
    face = np.minimum(face, len(area) - 1)
    r1, r2 = rng.random((2, count))
    flip = r1 + r2 > 1
    r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
    t = tri[face]
    pts = t[:, 0] + r1[:, None] * (t[:, 1] - t[:, 0]) + r2[:, None] * (t[:, 2] - t[:, 0])
    return PointSet(pts, _unit(cross[face]))


# A `vertices` point set stands for the surface only where the mesh's edges are short: faces longer than
# COARSE_EDGE_VOXELS voxels holding more than COARSE_AREA_SHARE of the area make it meaningless.
COARSE_EDGE_VOXELS = 10.0
COARSE_AREA_SHARE = 0.1


def check_vertex_sampling(mesh: trimesh.Trimesh, where: str, voxel_size: float) -> None:
    """Refuse a vertex point set on a coarsely tessellated mesh (e.g. walls of two triangles each),
    whose vertices do not sample its surface; the message names the mesh and the way out."""
    if len(mesh.faces) == 0:
        return  # a point cloud: its points are the samples
    longest = mesh.edges_unique_length[mesh.faces_unique_edges].max(axis=1)
    limit = COARSE_EDGE_VOXELS * voxel_size
    area = mesh.area_faces
    share = float(area[longest > limit].sum() / max(area.sum(), 1e-12))
    if share > COARSE_AREA_SHARE:
        raise MeshEvalError(
            f"{where}: too coarse for the `vertices` point set ({share:.0%} of its area is in faces with edges "
            f"over {limit:.2f} m, up to {longest.max():.2f} m), so its vertices do not sample its surface; "
            "use points=surface (eval=visibility) or a mesh subdivided to edges near the voxel size"
        )


def make_points(mesh: trimesh.Trimesh, kind: str, voxel_size: float = 0.02, count: int = 200_000,
                seed: int = 0) -> PointSet:
    """The named point set of a mesh: `vertices` or `surface`."""
    if kind == "vertices":
        return vertex_points(mesh, voxel_size)
    if kind == "surface":
        return surface_points(mesh, count, seed)
    raise ValueError(f"unknown point set {kind!r}; expected one of {POINT_SETS}")
