"""Visibility culling: keep points inside some camera's frustum and not occluded there."""

from __future__ import annotations

import numpy as np
import torch

from ncsdf.eval.cameras import EvalCameras
from ncsdf.eval.rasterize import DepthRasterizer


def visible_in_view(points: np.ndarray, depth: np.ndarray, K: np.ndarray, c2w: np.ndarray, near: float,
                    tolerance: float) -> np.ndarray:
    """Points (N,3) that project into the image at depth >= near and lie no more than `tolerance`
    behind the rendered depth at their nearest pixel (a pixel with no surface occludes nothing)."""
    h, w = depth.shape
    R, t = c2w[:3, :3], c2w[:3, 3]
    pc = (points - t) @ R
    z = pc[:, 2]
    zs = np.where(z > near, z, 1.0)
    u = np.floor(K[0, 0] * pc[:, 0] / zs + K[0, 2] + 0.5)
    v = np.floor(K[1, 1] * pc[:, 1] / zs + K[1, 2] + 0.5)
    ok = (z > near) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    ui, vi = u[ok].astype(np.int64), v[ok].astype(np.int64)
    d = depth[vi, ui]
    seen = (d <= 0) | (z[ok] <= d + tolerance)
    out = np.zeros(len(points), dtype=bool)
    out[np.nonzero(ok)[0][seen]] = True
    return out


def visible_mask(points: np.ndarray, rasterizer: DepthRasterizer, cameras: EvalCameras, near: float = 0.05,
                 tolerance: float = 0.02, cull_backfaces: bool = False,
                 extra_points: list[np.ndarray] | None = None) -> list[np.ndarray]:
    """Visibility of `points` (and of each array in `extra_points`) against the rasterizer's mesh,
    seen from any camera; each view's depth is rendered once and shared by all point arrays."""
    sets = [np.asarray(points, dtype=np.float64)] + [np.asarray(p, dtype=np.float64) for p in (extra_points or [])]
    masks = [np.zeros(len(p), dtype=bool) for p in sets]
    with torch.no_grad():
        for K, c2w in zip(cameras.K, cameras.c2w):
            depth = rasterizer.depth(K, c2w, cameras.width, cameras.height, near, cull_backfaces)
            for p, m in zip(sets, masks):
                todo = ~m
                if todo.any():
                    m[todo] |= visible_in_view(p[todo], depth, K, c2w, near, tolerance)
    return masks
