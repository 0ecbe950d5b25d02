"""Handheld-scan camera path: a walk around a loop inside the room, looking across it.

Cameras follow the design's OpenCV convention (x right, y down, z forward); poses here are
camera-to-world in the metric world frame (z up). Every camera centre is kept at least
`camera_clearance` from every surface.
"""

from __future__ import annotations

import numpy as np

from ncsdf.data.synthetic.geometry import SceneGeometry
from ncsdf.data.synthetic.params import SyntheticParams


def intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """Pinhole K with pixel (u, v) centred at coordinates (u, v) and square pixels."""
    fx = (width / 2.0) / np.tan(np.radians(fov_deg) / 2.0)
    return np.array([[fx, 0.0, (width - 1) / 2.0], [0.0, fx, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def look_at(eye: np.ndarray, target: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """OpenCV camera-to-world looking from eye to target with world z up, rolled about the view axis."""
    f = target - eye
    f = f / np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    c, s = np.cos(roll), np.sin(roll)
    x, y = c * right + s * down, -s * right + c * down
    c2w = np.eye(4)
    c2w[:3, :3] = np.stack([x, y, f], axis=1)
    c2w[:3, 3] = eye
    return c2w


def camera_path(params: SyntheticParams, geometry: SceneGeometry, size: np.ndarray) -> np.ndarray:
    """(N, 4, 4) metric camera-to-world poses along a seeded loop, all in free space."""
    rng = np.random.default_rng([params.seed, 2])
    a, b = size[0] / 2 - params.path_margin, size[1] / 2 - params.path_margin
    ph = rng.uniform(0, 2 * np.pi, 6)
    poses = []
    for i in range(params.n_views):
        phi = 2 * np.pi * i / params.n_views + ph[0]
        radial = 1.0 + 0.12 * np.sin(3 * phi + ph[1])
        eye = np.array([a * radial * np.cos(phi), b * radial * np.sin(phi),
                        params.camera_height + 0.12 * np.sin(2 * phi + ph[2])])
        eye += rng.normal(0.0, 0.01, 3)
        look = phi + np.pi * (0.5 + 0.35 * np.sin(2 * phi + ph[3])) + rng.normal(0.0, 0.02)
        target = np.array([0.9 * size[0] / 2 * np.cos(look), 0.9 * size[1] / 2 * np.sin(look),
                           0.75 + 0.3 * np.sin(3 * phi + ph[4])])
        eye = _keep_clear(eye, geometry, params.camera_clearance)
        poses.append(look_at(eye, target, roll=0.05 * np.sin(5 * phi + ph[5]) + rng.normal(0.0, 0.01)))
    return np.stack(poses)


def _keep_clear(eye: np.ndarray, geometry: SceneGeometry, clearance: float) -> np.ndarray:
    """Move a camera toward the room's vertical axis until it is `clearance` from every surface."""
    p = eye.copy()
    for _ in range(60):
        if geometry.sdf(p[None])[0] >= clearance:
            return p
        p[:2] *= 0.95
    raise RuntimeError(f"cannot place a camera at {eye} with {clearance} m clearance; lower camera_clearance")
