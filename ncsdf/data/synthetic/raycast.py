"""Exact ray casting of the synthetic room (the generator's renderer): RGB, GT z-depth and GT camera-frame normals.

Rays follow docs/conventions.md: pixel (u, v) has its centre at coordinates (u, v) and camera-space
direction ((u-cx)/fx, (v-cy)/fy, 1). Depth is **z-depth** (distance along the camera's optical
axis, MonoSDF style): the surface point of pixel (u, v) is origin + depth * R @ dir_cam with the
unnormalised dir_cam above. Colour is Lambertian + ambient (with SDF ambient occlusion) plus a
Blinn-Phong specular term, averaged over supersample^2 sub-pixel rays; depth and normals come
from the ray through the pixel centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ncsdf.data.synthetic.geometry import SceneGeometry
from ncsdf.data.synthetic.layout import Decor
from ncsdf.data.synthetic.materials import MaterialTable

_CHUNK = 1 << 15  # rays per batch: large enough to vectorise, small enough to stay in cache
_AO_STEPS = ((0.04, 0.35), (0.12, 0.3), (0.3, 0.25))  # (distance along the normal, weight)


@dataclass
class View:
    """One rendered view; arrays are (H, W[, 3])."""

    rgb: np.ndarray  # float32 in [0, 1]
    depth: np.ndarray  # z-depth in metres, float64
    normal: np.ndarray  # unit GT normals in the camera frame (OpenCV axes), float32
    ray_dir: np.ndarray  # unit ray directions in the camera frame, float32


def pixel_dirs(K: np.ndarray, width: int, height: int, offset: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Unnormalised camera-space directions ((u-cx)/fx, (v-cy)/fy, 1) at pixel centres + offset, (H, W, 3)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64) + offset[0], np.arange(height, dtype=np.float64) + offset[1])
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)


def shade(points: np.ndarray, normals: np.ndarray, prim: np.ndarray, view_dirs: np.ndarray,
          geometry: SceneGeometry, table: MaterialTable, decor: Decor) -> np.ndarray:
    """Linear-light colour at surface points seen along unit `view_dirs` (camera -> point)."""
    albedo, ks, shin = table.shade_params(points, normals, prim)
    occ = np.zeros(len(points))
    for dist, weight in _AO_STEPS:
        occ += weight * np.clip((dist - geometry.sdf(points + dist * normals)) / dist, 0.0, 1.0)
    ao = 1.0 - occ
    ambient = (0.32 + 0.08 * normals[:, 2]) * ao
    diffuse, spec = np.zeros(len(points)), np.zeros(len(points))
    to_eye = -view_dirs
    for light, power in zip(decor.lights, decor.light_power):
        vec = light - points
        dist = np.linalg.norm(vec, axis=1)
        ldir = vec / dist[:, None]
        atten = power / (1.0 + (dist / 2.5) ** 2)
        ndl = np.einsum("ij,ij->i", normals, ldir)
        diffuse += 0.75 * np.maximum(ndl, 0.0) * atten * (0.6 + 0.4 * ao)
        half = ldir + to_eye
        half /= np.linalg.norm(half, axis=1, keepdims=True)
        ndh = np.maximum(np.einsum("ij,ij->i", normals, half), 0.0)
        spec += np.where(ndl > 0, ndh**shin, 0.0) * atten
    return albedo * (ambient + diffuse)[:, None] + (ks * spec)[:, None]


def _trace(geometry: SceneGeometry, table: MaterialTable, decor: Decor, origin: np.ndarray, dirs_world: np.ndarray,
           want_color: bool):
    """Nearest hits (and optionally colour) for unit world rays from one origin, chunked."""
    n = len(dirs_world)
    t = np.empty(n)
    normals = np.empty((n, 3))
    color = np.empty((n, 3)) if want_color else None
    for s in range(0, n, _CHUNK):
        d = dirs_world[s : s + _CHUNK]
        o = np.broadcast_to(origin, d.shape)
        hit = geometry.intersect(o, d)
        t[s : s + _CHUNK], normals[s : s + _CHUNK] = hit.t, hit.normals
        if want_color:
            color[s : s + _CHUNK] = shade(hit.points, hit.normals, hit.prim, d, geometry, table, decor)
    return t, normals, color


def to_display(linear: np.ndarray) -> np.ndarray:
    """Clip and gamma-encode linear colour to [0, 1]."""
    return np.clip(linear, 0.0, 1.0) ** (1.0 / 2.2)


def render_view(geometry: SceneGeometry, table: MaterialTable, decor: Decor, K: np.ndarray, c2w: np.ndarray,
                width: int, height: int, supersample: int = 2) -> View:
    """Render one view from a metric camera-to-world pose."""
    R, origin = c2w[:3, :3], c2w[:3, 3]
    dirs_cam = pixel_dirs(K, width, height)
    norm = np.linalg.norm(dirs_cam, axis=-1, keepdims=True)
    unit_cam = (dirs_cam / norm).reshape(-1, 3)
    t, n_world, color = _trace(geometry, table, decor, origin, unit_cam @ R.T, want_color=supersample == 1)
    if supersample > 1:
        offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
        acc = np.zeros((height * width, 3))
        for du in offsets:
            for dv in offsets:
                sub = pixel_dirs(K, width, height, (du, dv)).reshape(-1, 3)
                sub /= np.linalg.norm(sub, axis=-1, keepdims=True)
                acc += to_display(_trace(geometry, table, decor, origin, sub @ R.T, want_color=True)[2])
        rgb = acc / supersample**2
    else:
        rgb = to_display(color)
    depth = t.reshape(height, width) / norm[..., 0]  # ray distance -> z-depth (dir_cam has z = 1)
    normal_cam = (n_world @ R).reshape(height, width, 3)
    return View(
        rgb=rgb.reshape(height, width, 3).astype(np.float32),
        depth=depth,
        normal=normal_cam.astype(np.float32),
        ray_dir=unit_cam.reshape(height, width, 3).astype(np.float32),
    )
