"""Fixture scenes for the reader tests, written in each exact on-disk format from the analytic room,
plus checks that the fixtures themselves are right (exact normals, consistent cameras)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ncsdf.data.analytic import AnalyticRoom, orbit_cameras, sphere_trace
from ncsdf.data.readers.common import monosdf_normalization, to_normalized
from ncsdf.data.readers.icl import ICL_CX, ICL_CY, ICL_FX, ICL_FY, ICL_HEIGHT, ICL_WIDTH
from ncsdf.data.readers.monosdf import write_monosdf
from ncsdf.data.scene import Scene

ROOM = AnalyticRoom()


def pixel_dirs(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """Unit camera-frame ray directions of every pixel, row-major (docs/conventions.md)."""
    v, u = np.meshgrid(np.arange(height, dtype=np.float64), np.arange(width, dtype=np.float64), indexing="ij")
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def trace(K: np.ndarray, c2w: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Metric hit points and world normals of every pixel of one camera (metric c2w)."""
    dirs = pixel_dirs(K, width, height) @ c2w[:3, :3].T
    origins = np.broadcast_to(c2w[:3, 3], dirs.shape)
    hit = origins + sphere_trace(ROOM, origins, dirs)[:, None] * dirs
    return hit, ROOM.normal(hit)


def room_scene(num_views: int = 4, width: int = 32, height: int = 24, K: np.ndarray | None = None,
               seed: int = 0) -> Scene:
    """Analytic room seen by `num_views` cameras with intrinsics K (default ICL's, scaled to the size)."""
    if K is None:
        sx, sy = width / ICL_WIDTH, height / ICL_HEIGHT
        K = np.array([[ICL_FX * sx, 0, (ICL_CX + 0.5) * sx - 0.5], [0, -ICL_FY * sy, (ICL_CY + 0.5) * sy - 0.5],
                      [0, 0, 1.0]])
    c2w_world = orbit_cameras(num_views, radius=0.9, height=-0.1, seed=seed)
    light = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    images, normals = [], []
    for c2w in c2w_world:
        hit, n_world = trace(K, c2w, width, height)
        rgb = np.clip(ROOM.albedo(hit) * (0.45 + 0.55 * np.abs(n_world @ light))[:, None], 0, 1)
        images.append(rgb.reshape(height, width, 3))
        normals.append((n_world @ c2w[:3, :3]).reshape(height, width, 3))
    scale_mat = monosdf_normalization(c2w_world[:, :3, 3])
    return Scene(name="room", images=np.stack(images).astype(np.float32), normals=np.stack(normals).astype(np.float32),
                 K=np.repeat(K[None], num_views, 0).astype(np.float32),
                 c2w=to_normalized(c2w_world, scale_mat).astype(np.float32), scale_mat=scale_mat,
                 depths=np.random.default_rng(seed).uniform(0.5, 3, (num_views, height, width)).astype(np.float32))


def write_scannet_layout(scene: Scene, data_root: Path, scan: str = "scan1", mesh_id: str = "0050_00") -> Path:
    """MonoSDF's ScanNet layout: scannet/<scan>/ (MonoSDF files + pose/ + intrinsic/) and GTmesh_lowres/."""
    root = write_monosdf(scene, Path(data_root) / "scannet" / scan)
    (root / "pose").mkdir(exist_ok=True)
    (root / "intrinsic").mkdir(exist_ok=True)
    for i, c2w in enumerate(scene.c2w_world()):
        np.savetxt(root / "pose" / f"{i}.txt", c2w)
    K4 = np.eye(4)
    K4[:3, :3] = scene.K[0]
    np.savetxt(root / "intrinsic" / "intrinsic_color.txt", K4)
    gt = Path(data_root) / "scannet" / "GTmesh_lowres" / f"{mesh_id}.obj"
    gt.parent.mkdir(parents=True, exist_ok=True)
    ROOM.mesh().export(gt)
    return root


def test_fixture_normals_are_exact_and_unit():
    scene = room_scene(2, 16, 12)
    norms = np.linalg.norm(scene.normals, axis=-1)
    assert np.allclose(norms, 1, atol=1e-5)
    # Camera-frame normals face the camera (negative z) wherever a wall is seen.
    assert (scene.normals[..., 2] < 0).mean() > 0.95


def test_fixture_metric_cameras_round_trip():
    scene = room_scene(3, 16, 12)
    c2w_world = orbit_cameras(3, radius=0.9, height=-0.1, seed=0)
    assert np.allclose(scene.c2w_world(), c2w_world, atol=1e-5)
