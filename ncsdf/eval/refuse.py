"""MonoSDF / ManhattanSDF ScanNet re-fusion: render the mesh's depth at the evaluation cameras and
fuse it into a TSDF; the extracted mesh replaces the prediction (this is the protocol's culling)."""

from __future__ import annotations

import numpy as np
import trimesh

from ncsdf.eval.cameras import EvalCameras
from ncsdf.eval.render import DepthRenderer
from ncsdf.eval.tsdf import TSDFVolume


def refuse_mesh(mesh: trimesh.Trimesh, cameras: EvalCameras, near: float = 0.05, voxel_length: float = 0.01,
                sdf_trunc: float = 0.03, depth_trunc: float = 5.0, cull_backfaces: bool = True,
                device: str = "cpu") -> trimesh.Trimesh:
    """TSDF re-fusion of `mesh` seen from `cameras` (defaults: MonoSDF's ScanNet evaluation)."""
    renderer = DepthRenderer(mesh, device)
    bounds = np.asarray(mesh.bounds)
    volume = TSDFVolume(bounds, voxel_length, sdf_trunc, depth_trunc, device=device)
    for K, c2w in zip(cameras.K, cameras.c2w):
        depth = renderer.render(K, c2w, cameras.width, cameras.height, near, cull_backfaces)
        volume.integrate(depth, K, c2w)
    return volume.extract_mesh()
