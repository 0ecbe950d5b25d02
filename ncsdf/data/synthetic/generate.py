"""Generate a synthetic scene folder (MonoSDF format + GT) and cache it by a hash of its parameters.

Folder contents:
  cameras.npz, NNNNNN_rgb.png, NNNNNN_normal.npy (prior, (3,H,W) in [0,1]), NNNNNN_depth.npy
  (monocular depth prior: unknown per-image scale and shift)   -- written by write_monosdf
  gt_mesh.ply          exact GT mesh, metric world coordinates, faces toward free space
  gt/NNNNNN_normal.npy GT camera-frame normals, same encoding as the priors ((3,H,W) in [0,1])
  gt/NNNNNN_depth.npy  GT z-depth in metres (distance along the optical axis), (H,W) float32
  gt/cameras_world.npz K (N,3,3) and metric camera-to-world c2w_world (N,4,4)
  preview.png          rgb | GT normal | prior normal | prior angular error for a few views
  manifest.json        all parameters, cache key, layout summary, prior statistics, timing
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ncsdf.data.readers.monosdf import write_monosdf
from ncsdf.data.scene import Scene
from ncsdf.data.synthetic.camera_path import camera_path, intrinsics
from ncsdf.data.synthetic.layout import Room, build_room
from ncsdf.data.synthetic.materials import MaterialTable
from ncsdf.data.synthetic.params import GENERATOR_VERSION, SyntheticParams
from ncsdf.data.synthetic.preview import write_contact_sheet
from ncsdf.data.synthetic.priors import angular_error_deg, simulate_depth_prior, simulate_normal_prior
from ncsdf.data.synthetic.raycast import render_view

MANIFEST = "manifest.json"


def room_scale_mat(size: np.ndarray, margin: float = 0.05) -> np.ndarray:
    """normalized -> metric: room centred, one uniform scale so the room plus margin fits [-1, 1]^3."""
    s = (1.0 + margin) * float(np.max(size)) / 2.0
    mat = np.diag([s, s, s, 1.0])
    mat[:3, 3] = [0.0, 0.0, size[2] / 2.0]
    return mat


def world_to_normalized_pose(c2w_world: np.ndarray, scale_mat: np.ndarray) -> np.ndarray:
    """Metric camera-to-world poses (N,4,4) -> normalized-frame poses (rotation unchanged)."""
    out = c2w_world.copy()
    out[:, :3, 3] = (c2w_world[:, :3, 3] - scale_mat[:3, 3]) / scale_mat[0, 0]
    return out


def _encode_normal(n: np.ndarray) -> np.ndarray:
    return (n.transpose(2, 0, 1) * 0.5 + 0.5).astype(np.float32)


def generate_scene(params: SyntheticParams, out_dir: str | Path, progress: bool = True) -> Path:
    """Render the scene described by `params` into `out_dir` (created; existing files are overwritten)."""
    t_start = time.perf_counter()
    out_dir = Path(out_dir)
    (out_dir / "gt").mkdir(parents=True, exist_ok=True)
    room: Room = build_room(params)
    poses = camera_path(params, room.geometry, room.size)
    K = intrinsics(params.width, params.height, params.fov_deg)
    table = MaterialTable(room.geometry, room.decor)
    scale_mat = room_scale_mat(room.size)

    n, h, w = params.n_views, params.height, params.width
    images = np.empty((n, h, w, 3), np.float32)
    priors = np.empty((n, h, w, 3), np.float32)
    mono_depth = np.empty((n, h, w), np.float32)
    errors, depth_affine = [], []
    preview_ids = set(np.linspace(0, n - 1, min(params.preview_views, n)).round().astype(int).tolist())
    preview = ([], [], [], [])
    for i in tqdm(range(n), desc="synthetic views", disable=not progress, leave=False):
        view = render_view(room.geometry, table, room.decor, K, poses[i], w, h, params.supersample)
        rng = np.random.default_rng([params.seed, 3, i])
        priors[i] = simulate_normal_prior(view.normal, view.ray_dir, params, rng)
        mono_depth[i], a, b = simulate_depth_prior(view.depth, params, rng)
        images[i] = view.rgb
        err = angular_error_deg(priors[i], view.normal)
        errors.append(float(err.mean()))
        depth_affine.append([a, b])
        np.save(out_dir / "gt" / f"{i:06d}_normal.npy", _encode_normal(view.normal))
        np.save(out_dir / "gt" / f"{i:06d}_depth.npy", view.depth.astype(np.float32))
        if i in preview_ids:
            for store, item in zip(preview, (view.rgb, view.normal, priors[i], err)):
                store.append(item)
    t_render = time.perf_counter() - t_start

    scene = Scene(
        name=params.folder_name(), images=images, normals=priors, K=np.repeat(K[None], n, 0).astype(np.float32),
        c2w=world_to_normalized_pose(poses, scale_mat).astype(np.float32), scale_mat=scale_mat, depths=mono_depth,
    )
    write_monosdf(scene, out_dir)
    np.savez(out_dir / "gt" / "cameras_world.npz", K=np.repeat(K[None], n, 0), c2w_world=poses)
    room.geometry.mesh().export(out_dir / "gt_mesh.ply")
    if preview[0]:
        write_contact_sheet(out_dir / "preview.png", *preview)
    manifest = {
        "generator": "ncsdf.data.synthetic",
        "version": GENERATOR_VERSION,
        "key": params.key(),
        "params": params.to_dict(),
        "conventions": {
            "world": "metric, z up, floor at z=0, room centred at x=y=0",
            "scale_mat": "normalized -> metric world (MonoSDF); room + 5% margin inside [-1,1]^3",
            "cameras": "OpenCV (x right, y down, z forward); pixel (u,v) centre at (u,v)",
            "depth": "z-depth (along the optical axis); point = origin + depth * R @ ((u-cx)/fx, (v-cy)/fy, 1)",
            "gt/NNNNNN_depth.npy": "GT z-depth in metres, (H,W) float32",
            "gt/NNNNNN_normal.npy": "GT normals in the camera frame, (3,H,W) in [0,1] like the priors",
            "NNNNNN_depth.npy": "monocular depth prior: scale * blur(z) * (1 + noise) + shift, per-image scale/shift",
        },
        "layout": room.summary,
        "objects": room.geometry.describe(),
        "depth_prior_scale_shift": depth_affine,
        "prior_normal_error_deg": {"mean": float(np.mean(errors)), "per_view_mean": errors},
        "timing_s": {"render_and_priors": round(t_render, 3), "total": round(time.perf_counter() - t_start, 3)},
    }
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=1))
    return out_dir


def ensure_scene(params: SyntheticParams, cache_dir: Path, progress: bool = True) -> Path:
    """The scene folder for `params` under `cache_dir`, generated once and reused afterwards.

    The folder is named by the parameters' hash; it is rendered into a temporary sibling and
    renamed into place when complete, so an interrupted run never leaves a half scene behind.
    """
    cache_dir = Path(cache_dir)
    final = cache_dir / params.folder_name()
    if (final / MANIFEST).is_file():
        return final
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = cache_dir / f".{final.name}.tmp{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        generate_scene(params, tmp, progress=progress)
        if final.exists() and not (final / MANIFEST).is_file():
            shutil.rmtree(final)  # an incomplete folder from an older crash
        try:
            os.replace(tmp, final)
        except OSError:
            if not (final / MANIFEST).is_file():  # lost a race only if the winner finished
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final
