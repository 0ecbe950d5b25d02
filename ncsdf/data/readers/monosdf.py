"""MonoSDF on-disk format: cameras.npz + NNNNNN_rgb.png + NNNNNN_normal.npy [+ NNNNNN_depth.npy].

`cameras.npz` holds `world_mat_i` (K @ w2c in metric world, 4x4) and `scale_mat_i` (normalized ->
metric world); P = world_mat @ scale_mat decomposes into K and the normalized c2w. Normal files are
(3, H, W) in [0, 1] in the camera frame; in memory they are (H, W, 3) unit vectors in [-1, 1].
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ncsdf.data.readers.common import (
    MAX_LISTED,
    decode_monosdf_normal,
    list_names,
    load_depths,
    load_images,
    load_normals,
    load_npy,
    require_dir,
    require_file,
    require_paired,
)
from ncsdf.data.scene import Scene, SceneError


def decompose_projection(P: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    """Split a 3x4 projection matrix into intrinsics K and camera-to-world c2w (4x4)."""
    if not np.all(np.isfinite(P)):
        raise SceneError(f"{where}: camera matrix has non-finite values")
    if abs(np.linalg.det(P[:3, :3])) < 1e-12:
        raise SceneError(f"{where}: camera matrix is singular and does not decompose into K, R, t")
    K, R, t = cv2.decomposeProjectionMatrix(P.astype(np.float64))[:3]
    if abs(t[3, 0]) < 1e-12:
        raise SceneError(f"{where}: camera matrix does not decompose (camera centre at infinity)")
    K = K / K[2, 2]
    c2w = np.eye(4)
    c2w[:3, :3] = R.T
    c2w[:3, 3] = (t[:3] / t[3])[:, 0]
    if K[0, 0] <= 0 or K[1, 1] <= 0 or np.linalg.det(R) < 0:
        raise SceneError(f"{where}: camera matrix does not decompose into K with fx, fy > 0 and a rotation "
                         f"(got fx={K[0, 0]:.3g}, fy={K[1, 1]:.3g}, det R={np.linalg.det(R):.3g})")
    return K, c2w


def load_monosdf_normal(path: Path, height: int, width: int) -> np.ndarray:
    """Read a (3, H, W) [0, 1] normal file as (H, W, 3) unit vectors in [-1, 1]."""
    path = Path(path)
    return decode_monosdf_normal(load_npy(path, "normal prior"), path, height, width)[0]


def _frames(root: Path, suffix: str) -> dict[str, Path]:
    """Frame id (file name without the suffix) -> path, for every `*<suffix>` in root."""
    return {p.name[: -len(suffix)]: p for p in sorted(root.glob(f"*{suffix}"))}


def _paired(root: Path, rgb: dict[str, Path], other: dict[str, Path], suffix: str, what: str) -> list[Path]:
    """`other`'s files in rgb order; any image without a file and any file without an image is an error
    naming them (`what` says what the files are, e.g. "normal prior")."""
    missing = [(root / f"{k}{suffix}", rgb[k].name) for k in rgb if k not in other]
    unpaired = [(other[k], f"{k}_rgb.png") for k in other if k not in rgb]
    require_paired(what, missing, len(rgb), unpaired, root)
    return [other[k] for k in rgb]


def read_monosdf_cameras(cam_file: Path, n: int, images: list[str] | None = None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K (n,3,3), normalized c2w (n,4,4) and scale_mat (4,4) from cameras.npz for n images
    (`images`: their file names, in index order, to name the ones without a camera)."""
    require_file(cam_file, "camera file (cameras.npz with world_mat_i and scale_mat_i)")
    try:
        cams = dict(np.load(cam_file))
    except Exception as exc:  # noqa: BLE001
        raise SceneError(f"{cam_file}: cannot be read as an .npz archive ({exc})") from None
    missing = [i for i in range(n) if f"world_mat_{i}" not in cams or f"scale_mat_{i}" not in cams]
    if missing:
        which = f" (images {list_names([images[i] for i in missing])})" if images is not None else ""
        raise SceneError(f"{cam_file}: {n} images but no world_mat/scale_mat for indices "
                         f"{missing[:MAX_LISTED]}{' and more' if len(missing) > MAX_LISTED else ''}{which}")
    extra = sorted(int(k[10:]) for k in cams if k.startswith("world_mat_") and k[10:].isdigit() and int(k[10:]) >= n)
    if extra:
        raise SceneError(f"{cam_file}: {n} images but {n + len(extra)} cameras "
                         f"({list_names([f'world_mat_{i}' for i in extra])} {'has' if len(extra) == 1 else 'have'} "
                         f"no image)")
    Ks, c2ws = np.empty((n, 3, 3)), np.empty((n, 4, 4))
    for i in range(n):
        wm, sm = np.asarray(cams[f"world_mat_{i}"], np.float64), np.asarray(cams[f"scale_mat_{i}"], np.float64)
        if wm.shape not in ((4, 4), (3, 4)) or sm.shape != (4, 4):
            raise SceneError(f"{cam_file}: world_mat_{i} must be 4x4 (or 3x4) and scale_mat_{i} 4x4, "
                             f"got {wm.shape} and {sm.shape}")
        if not (np.all(np.isfinite(wm)) and np.all(np.isfinite(sm))):
            raise SceneError(f"{cam_file}: world_mat_{i} or scale_mat_{i} has non-finite values (a lost-tracking pose?)")
        P = wm[:3, :4] @ sm
        Ks[i], c2ws[i] = decompose_projection(P, f"{cam_file} (world_mat_{i} @ scale_mat_{i})")
    scale_mat = np.asarray(cams["scale_mat_0"], np.float64)
    if not np.all(np.isfinite(scale_mat)) or abs(np.linalg.det(scale_mat[:3, :3])) < 1e-12:
        raise SceneError(f"{cam_file}: scale_mat_0 must be finite and invertible")
    return Ks, c2ws, scale_mat


def read_monosdf(root: str | Path, name: str | None = None, load_depth: bool = True) -> Scene:
    """Load a scene directory in MonoSDF format into a validated Scene (decoding on a thread pool)."""
    root = Path(root)
    require_dir(root, "scene directory")
    cam_file = require_file(root / "cameras.npz", "camera file (cameras.npz with world_mat_i and scale_mat_i)")
    rgb = _frames(root, "_rgb.png")
    if not rgb:
        raise SceneError(f"{root}: no *_rgb.png images found")
    normal_files = _paired(root, rgb, _frames(root, "_normal.npy"), "_normal.npy", "normal prior")
    depth_found = _frames(root, "_depth.npy") if load_depth else {}
    depth_files = _paired(root, rgb, depth_found, "_depth.npy", "depth prior") if depth_found else []
    Ks, c2ws, scale_mat = read_monosdf_cameras(cam_file, len(rgb), [p.name for p in rgb.values()])
    images = load_images(list(rgb.values()))
    h, w = images.shape[1:3]
    normals, stats = load_normals(normal_files, h, w)
    depths = load_depths(depth_files, h, w) if depth_files else None
    gt = root / "gt_mesh.ply"
    return Scene(
        name=name or root.name,
        images=images,
        normals=normals,
        K=Ks.astype(np.float32),
        c2w=c2ws.astype(np.float32),
        scale_mat=scale_mat,
        depths=depths,
        gt_mesh_path=gt if gt.is_file() else None,
        root=root,
        extras={"format": "monosdf", "frames": [p.name for p in rgb.values()], **stats},
    )


def write_monosdf(scene: Scene, root: str | Path) -> Path:
    """Write a Scene in MonoSDF format (the inverse of read_monosdf)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    cams = {}
    for i in range(scene.num_images):
        K4 = np.eye(4)
        K4[:3, :3] = scene.K[i]
        c2w_norm = scene.c2w[i].astype(np.float64)
        # world_mat @ scale_mat must equal K @ inv(c2w_norm), so world_mat = K @ inv(c2w_norm) @ inv(scale_mat).
        world_mat = K4 @ np.linalg.inv(c2w_norm) @ np.linalg.inv(scene.scale_mat)
        cams[f"world_mat_{i}"] = world_mat
        cams[f"scale_mat_{i}"] = scene.scale_mat
        rgb = np.clip(np.round(scene.images[i] * 255.0), 0, 255).astype(np.uint8)
        cv2.imwrite(str(root / f"{i:06d}_rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        np.save(root / f"{i:06d}_normal.npy", (scene.normals[i].transpose(2, 0, 1) * 0.5 + 0.5).astype(np.float32))
        if scene.depths is not None:
            np.save(root / f"{i:06d}_depth.npy", scene.depths[i].astype(np.float32))
    np.savez(root / "cameras.npz", **cams)
    return root
