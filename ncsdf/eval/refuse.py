"""MonoSDF / ManhattanSDF ScanNet re-fusion: render the mesh's depth at the evaluation cameras and
fuse it into a TSDF; the extracted mesh replaces the prediction (this is the protocol's culling)."""

from __future__ import annotations

import numpy as np
import trimesh

from ncsdf.eval.cameras import EvalCameras
from ncsdf.eval.rasterize import DepthRasterizer
from ncsdf.eval.tsdf import TSDFVolume


def refuse_mesh(mesh: trimesh.Trimesh, cameras: EvalCameras, near: float = 0.05, voxel_length: float = 0.01,
                sdf_trunc: float = 0.03, depth_trunc: float = 5.0, cull_backfaces: bool = True,
                device: str = "cpu", half_pixel_shift: bool = False) -> trimesh.Trimesh:
    """TSDF re-fusion of `mesh` seen from `cameras` (defaults: MonoSDF's ScanNet evaluation).

    `half_pixel_shift` reproduces MonoSDF's script: its pyrender depth samples pixel (u, v) at
    (u + 0.5, v + 0.5) while its Open3D fusion back-projects that pixel at (u, v). We render with the
    principal point moved by -0.5 px (so pixel u samples u + 0.5) and fuse with the true intrinsics.
    """
    rasterizer = DepthRasterizer(mesh, device)
    bounds = np.asarray(mesh.bounds)
    volume = TSDFVolume(bounds, voxel_length, sdf_trunc, depth_trunc, device=device)
    for K, c2w in zip(cameras.K, cameras.c2w):
        K_render = np.array(K, dtype=np.float64)
        if half_pixel_shift:
            K_render[:2, 2] -= 0.5
        depth = rasterizer.depth(K_render, c2w, cameras.width, cameras.height, near, cull_backfaces)
        volume.integrate(depth, K, c2w)
    return volume.extract_mesh()
