"""MonoSDF on-disk format: cameras.npz + NNNNNN_rgb.png + NNNNNN_normal.npy [+ NNNNNN_depth.npy].

`cameras.npz` holds `world_mat_i` (K @ w2c in metric world, 4x4) and `scale_mat_i` (normalized ->
metric world); P = world_mat @ scale_mat decomposes into K and the normalized c2w. Normal files are
(3, H, W) in [0, 1] in the camera frame; in memory they are (H, W, 3) unit vectors in [-1, 1].
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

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
    return K, c2w


def _frame_files(root: Path, suffix: str) -> list[Path]:
    return sorted(root.glob(f"*{suffix}"))


def load_rgb(path: Path) -> np.ndarray:
    """Read an 8-bit image as (H, W, 3) float32 RGB in [0, 1]."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SceneError(f"{path}: cannot be read as an image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def load_monosdf_normal(path: Path, height: int, width: int) -> np.ndarray:
    """Read a (3, H, W) [0, 1] normal file as (H, W, 3) unit vectors in [-1, 1]."""
    try:
        raw = np.load(path)
    except Exception as exc:  # noqa: BLE001 - any unreadable file gets one clear message
        raise SceneError(f"{path}: cannot be read as a .npy array ({exc})") from None
    if raw.shape != (3, height, width):
        raise SceneError(f"{path}: normal prior must have shape (3, {height}, {width}), got {raw.shape}")
    if not np.all(np.isfinite(raw)):
        raise SceneError(f"{path}: normal prior has non-finite values")
    if raw.min() < -1e-3 or raw.max() > 1 + 1e-3:
        raise SceneError(
            f"{path}: normal prior values must lie in [0, 1] (MonoSDF stores n*0.5+0.5), "
            f"got range {raw.min():.3f}..{raw.max():.3f}"
        )
    normal = raw.transpose(1, 2, 0).astype(np.float32) * 2.0 - 1.0
    norm = np.linalg.norm(normal, axis=-1, keepdims=True)
    if np.abs(norm - 1.0).max() > 0.05:
        raise SceneError(f"{path}: normal prior vectors are not unit length (norms {norm.min():.3f}..{norm.max():.3f})")
    return normal / np.maximum(norm, 1e-8)


def read_monosdf(root: str | Path, name: str | None = None, load_depth: bool = True) -> Scene:
    """Load a scene directory in MonoSDF format into a validated Scene."""
    root = Path(root)
    if not root.is_dir():
        raise SceneError(f"{root}: scene directory does not exist")
    cam_file = root / "cameras.npz"
    if not cam_file.is_file():
        raise SceneError(f"{cam_file}: missing camera file")
    rgb_files = _frame_files(root, "_rgb.png")
    normal_files = _frame_files(root, "_normal.npy")
    depth_files = _frame_files(root, "_depth.npy") if load_depth else []
    if not rgb_files:
        raise SceneError(f"{root}: no *_rgb.png images found")
    if len(normal_files) != len(rgb_files):
        raise SceneError(f"{root}: {len(rgb_files)} *_rgb.png images but {len(normal_files)} *_normal.npy priors")
    if depth_files and len(depth_files) != len(rgb_files):
        raise SceneError(f"{root}: {len(rgb_files)} *_rgb.png images but {len(depth_files)} *_depth.npy priors")
    cams = np.load(cam_file)
    n = len(rgb_files)
    missing = [i for i in range(n) if f"world_mat_{i}" not in cams or f"scale_mat_{i}" not in cams]
    if missing:
        raise SceneError(f"{cam_file}: {n} images but no world_mat/scale_mat for indices {missing[:10]}")

    images = []
    for path in rgb_files:
        img = load_rgb(path)
        if images and img.shape != images[0].shape:
            raise SceneError(f"{path}: image size {img.shape[:2]} differs from {rgb_files[0].name} {images[0].shape[:2]}")
        images.append(img)
    h, w = images[0].shape[:2]
    normals = [load_monosdf_normal(p, h, w) for p in normal_files]
    depths = None
    if depth_files:
        depths = []
        for path in depth_files:
            d = np.load(path).astype(np.float32)
            if d.shape != (h, w):
                raise SceneError(f"{path}: depth prior must have shape ({h}, {w}), got {d.shape}")
            depths.append(d)
        depths = np.stack(depths)

    Ks, c2ws = [], []
    scale_mat = cams["scale_mat_0"].astype(np.float64)
    for i in range(n):
        P = (cams[f"world_mat_{i}"] @ cams[f"scale_mat_{i}"])[:3, :4]
        K, c2w = decompose_projection(P, f"{cam_file} (world_mat_{i} @ scale_mat_{i})")
        Ks.append(K)
        c2ws.append(c2w)
    gt = root / "gt_mesh.ply"
    return Scene(
        name=name or root.name,
        images=np.stack(images),
        normals=np.stack(normals),
        K=np.stack(Ks).astype(np.float32),
        c2w=np.stack(c2ws).astype(np.float32),
        scale_mat=scale_mat,
        depths=depths,
        gt_mesh_path=gt if gt.is_file() else None,
        root=root,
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
