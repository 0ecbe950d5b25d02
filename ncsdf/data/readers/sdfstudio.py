"""sdfstudio on-disk format: `meta_data.json` plus the image and prior files it names.

Reference: sdfstudio's `sdfstudio_dataparser.py` and its `scripts/datasets/process_*_to_sdfstudio.py`.
- `camtoworld` (per frame, 4x4) is OpenCV axes (sdfstudio flips to OpenGL itself after loading) in
  sdfstudio's *world*, which the converters have already normalised (poses -= centre; *= scale).
- `worldtogt` maps that world to the GT (metric) frame: the converters store
  inv(scale * [I | -centre]), i.e. exactly MonoSDF's scale_mat. It is used as given, not inverted.
- `scene_box.aabb` bounds the scene in that world. When it is not [-1, 1]^3 we add a similarity T
  that maps the box into [-1, 1]^3 (centre to 0, longest side to 2): c2w = T @ camtoworld and
  scale_mat = worldtogt @ inv(T), so metric coordinates are unchanged.
- `mono_normal_path`: (3, H, W) .npy in [0, 1], camera frame (OpenCV), as MonoSDF;
  `mono_depth_path`: (H, W) .npy monocular depth.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ncsdf.data.readers.common import (
    check_intrinsics,
    check_pose,
    list_names,
    load_depths,
    load_images,
    load_normals,
    require_dir,
    require_file,
    require_files,
)
from ncsdf.data.scene import Scene, SceneError

SUPPORTED_CAMERA_MODELS = ("OPENCV", "PINHOLE")


def _matrix(value, shapes: tuple[tuple[int, ...], ...], where: str) -> np.ndarray:
    """A JSON nested list as a float array of one of `shapes`, or a SceneError naming it."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{where}: must be a numeric matrix of shape {shapes[0]}") from None
    if arr.shape not in shapes:
        raise SceneError(f"{where}: must have shape {' or '.join(map(str, shapes))}, got {arr.shape}")
    return arr


def box_normalization(aabb: np.ndarray) -> np.ndarray:
    """Similarity T mapping the box into [-1, 1]^3 (identity when the box already is [-1, 1]^3)."""
    lo, hi = aabb
    scale = 2.0 / float(np.max(hi - lo))
    T = np.eye(4)
    T[:3, :3] *= scale
    T[:3, 3] = -scale * (lo + hi) / 2.0
    return T


def check_similarity(M: np.ndarray, where: str) -> None:
    """A finite 4x4 rotation * uniform scale + translation (what scale_mat must be)."""
    if not np.all(np.isfinite(M)) or np.abs(M[3] - [0, 0, 0, 1]).max() > 1e-6:
        raise SceneError(f"{where}: must be a finite 4x4 affine matrix with last row 0 0 0 1")
    A = M[:3, :3]
    det = np.linalg.det(A)
    s2 = np.cbrt(det) ** 2 if det > 0 else 0.0
    if det <= 0 or np.abs(A.T @ A - s2 * np.eye(3)).max() > 1e-4 * max(s2, 1e-12):
        raise SceneError(f"{where}: must be a similarity (rotation, uniform positive scale, translation); "
                         f"det={det:.4g}")


def read_sdfstudio(root: str | Path, name: str | None = None, load_depth: bool = True,
                   gt_mesh: str | Path | None = None) -> Scene:
    """Load a scene in sdfstudio format into a validated Scene (see the module docstring for frames)."""
    root = Path(root)
    require_dir(root, "scene directory")
    meta_file = require_file(root / "meta_data.json", "sdfstudio meta_data.json")
    try:
        meta = json.loads(meta_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{meta_file}: not valid JSON ({exc})") from None
    for key in ("camera_model", "height", "width", "frames"):
        if key not in meta:
            raise SceneError(f"{meta_file}: missing key {key!r}")
    if meta["camera_model"] not in SUPPORTED_CAMERA_MODELS:
        raise SceneError(f"{meta_file}: camera_model {meta['camera_model']!r} is not supported "
                         f"(only undistorted pinhole: {', '.join(SUPPORTED_CAMERA_MODELS)})")
    frames = meta["frames"]
    if not isinstance(frames, list) or not frames:
        raise SceneError(f"{meta_file}: 'frames' must be a non-empty list")
    n, h, w = len(frames), int(meta["height"]), int(meta["width"])

    K, c2w = np.empty((n, 3, 3)), np.empty((n, 4, 4))
    rgb, normal, depth, no_depth = [], [], [], []
    for i, fr in enumerate(frames):
        where = f"{meta_file} (frames[{i}])"
        for key in ("rgb_path", "camtoworld", "intrinsics"):
            if key not in fr:
                raise SceneError(f"{where}: missing key {key!r}")
        if "mono_normal_path" not in fr:
            raise SceneError(f"{where}: no 'mono_normal_path'; NC-SDF needs a normal prior for every frame "
                             "(produce them with sdfstudio's extract_monocular_cues.py)")
        c2w[i] = _matrix(fr["camtoworld"], ((4, 4),), f"{where} camtoworld")
        check_pose(c2w[i], f"{where} camtoworld")
        K[i] = check_intrinsics(_matrix(fr["intrinsics"], ((3, 3), (4, 4)), f"{where} intrinsics"),
                                f"{where} intrinsics")
        frame = f"frames[{i}] ({fr['rgb_path']})"
        rgb.append((root / fr["rgb_path"], f"frames[{i}] (rgb_path in {meta_file.name})"))
        normal.append((root / fr["mono_normal_path"], f"{frame}, mono_normal_path in {meta_file.name}"))
        if load_depth and "mono_depth_path" in fr:
            depth.append((root / fr["mono_depth_path"], f"{frame}, mono_depth_path in {meta_file.name}"))
        elif load_depth:
            no_depth.append(frame)
    if depth and no_depth:
        raise SceneError(f"{meta_file}: {n} frames but only {len(depth)} have a mono_depth_path; "
                         f"{list_names(no_depth)} {'has' if len(no_depth) == 1 else 'have'} none")
    rgb = require_files("image", rgb, root)
    normal = require_files("normal prior", normal, root)
    depth = require_files("depth prior", depth, root)

    worldtogt = _matrix(meta.get("worldtogt", np.eye(4).tolist()), ((4, 4),), f"{meta_file} worldtogt")
    check_similarity(worldtogt, f"{meta_file} worldtogt")
    box = meta.get("scene_box", {}).get("aabb", [[-1, -1, -1], [1, 1, 1]])
    aabb = _matrix(box, ((2, 3),), f"{meta_file} scene_box.aabb")
    if not np.all(np.isfinite(aabb)) or np.any(aabb[1] <= aabb[0]):
        raise SceneError(f"{meta_file}: scene_box.aabb must be [[min x,y,z], [max x,y,z]] with max > min")
    T = box_normalization(aabb)
    c2w_norm = T @ c2w
    c2w_norm[:, :3, :3] /= T[0, 0]  # T's scale acts on positions only; rotations stay orthonormal
    scale_mat = worldtogt @ np.linalg.inv(T)

    images = load_images(rgb)
    if images.shape[1:3] != (h, w):
        raise SceneError(f"{rgb[0]}: image is {images.shape[1]}x{images.shape[2]} (HxW) but {meta_file.name} "
                         f"says height={h}, width={w}")
    normals, stats = load_normals(normal, h, w)
    depths = load_depths(depth, h, w) if depth else None
    gt = Path(gt_mesh) if gt_mesh is not None else None
    if gt is not None:
        require_file(gt, "GT mesh (dataset gt_mesh)")
    return Scene(
        name=name or root.name,
        images=images,
        normals=normals,
        K=K.astype(np.float32),
        c2w=c2w_norm.astype(np.float32),
        scale_mat=scale_mat,
        depths=depths,
        gt_mesh_path=gt,
        root=root,
        extras={"format": "sdfstudio", "frames": [str(p.relative_to(root)) for p in rgb], **stats},
    )


def write_sdfstudio(scene: Scene, root: str | Path, aabb: tuple = ((-1, -1, -1), (1, 1, 1))) -> Path:
    """Write a Scene in sdfstudio format (the inverse of read_sdfstudio for a [-1, 1]^3 box)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    T = box_normalization(np.asarray(aabb, dtype=np.float64))
    T_inv = np.linalg.inv(T)
    frames = []
    for i in range(scene.num_images):
        stem = f"{i:06d}"
        rgb = np.clip(np.round(scene.images[i] * 255.0), 0, 255).astype(np.uint8)
        cv2.imwrite(str(root / f"{stem}_rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        np.save(root / f"{stem}_normal.npy", (scene.normals[i].transpose(2, 0, 1) * 0.5 + 0.5).astype(np.float32))
        frame = {"rgb_path": f"{stem}_rgb.png", "mono_normal_path": f"{stem}_normal.npy",
                 "intrinsics": scene.K[i].astype(np.float64).tolist()}
        c2w = T_inv @ scene.c2w[i].astype(np.float64)
        c2w[:3, :3] = scene.c2w[i, :3, :3]
        frame["camtoworld"] = c2w.tolist()
        if scene.depths is not None:
            np.save(root / f"{stem}_depth.npy", scene.depths[i].astype(np.float32))
            frame["mono_depth_path"] = f"{stem}_depth.npy"
        frames.append(frame)
    meta = {
        "camera_model": "OPENCV",
        "height": scene.height,
        "width": scene.width,
        "has_mono_prior": True,
        "worldtogt": (scene.scale_mat @ T).tolist(),
        "scene_box": {"aabb": [list(aabb[0]), list(aabb[1])], "near": 0.05, "far": 2.5, "radius": 1.0,
                      "collider_type": "box"},
        "frames": frames,
    }
    (root / "meta_data.json").write_text(json.dumps(meta, indent=2))
    return root
