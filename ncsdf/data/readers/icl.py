"""ICL-NUIM living room (trajectories lr kt0..kt3) in the TUM-compatible PNG layout, with normal
priors from a folder of per-frame maps.

Layout of one trajectory folder (the `living_room_trajN_frei_png.tar.gz` archive, plus priors):
    rgb/0.png ... rgb/<n-1>.png       640x480 colour, frame number = file name
    depth/0.png ...                   (unused: the method trains from RGB + normal priors)
    livingRoomN.gt.sim                exact poses: 3 lines of 4 numbers ([R | t]) per frame
    livingRoomN.gt.freiburg           TUM poses: `timestamp tx ty tz qx qy qz qw` per frame
    <normal_dir>/<frame>.npy          normal prior, (3, H, W) in [0, 1], OpenCV camera frame (MonoSDF)
    <depth_dir>/<frame>.npy           optional monocular depth prior, (H, W)

Camera conventions. ICL-NUIM publishes K = [[481.2, 0, 319.5], [0, -480, 239.5], [0, 0, 1]]: the
negative fy means the `.gt.sim` camera frame has y pointing *up* (POV-Ray's camera: x right, y up,
z forward), in POV-Ray's world, which is the `living-room.obj` model mirrored in x (PoseRay flipped
x when converting the model; the images were rendered from that mirrored model). We express both in
OpenCV terms in the model's own frame:
    camera: flip y  (F = diag(1, -1, 1)), so fy = +480 and v = cy + 480 * y / z as usual;
    world:  mirror x (M = diag(-1, 1, 1)), taking POV-Ray's world back to living-room.obj's frame;
    c2w_opencv = M @ [R | t] @ F      (a proper rotation again: two reflections cancel).
Mirroring the world instead of the mesh is the same statement as "the GT model must be mirrored to
match the images", expressed in the model's frame: `living-room.obj` is then the GT as published,
with its own winding, and every pose is a rigid motion.

`.gt.freiburg` files follow the TUM convention (OpenCV camera axes, fy = +480, c2w); their world
frame differs from the model's, so `pose_to_world` (4x4, default identity) maps it; evaluation
against `living-room.obj` is defined for `.gt.sim`.

Normalisation into [-1, 1]^3 is MonoSDF's: centre = midpoint of the camera centres' bounding box,
scale = 2 / (largest side + margin), margin 3 m by default (configurable).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from ncsdf.data.readers.common import (
    check_pose,
    list_names,
    load_depths,
    load_images,
    load_normals,
    monosdf_normalization,
    natural_key,
    require_dir,
    require_file,
    require_paired,
    to_normalized,
)
from ncsdf.data.scene import Scene, SceneError

# Published intrinsics (https://www.doc.ic.ac.uk/~ahanda/VaFRIC/codes.html), 640 x 480.
ICL_FX, ICL_FY, ICL_CX, ICL_CY = 481.20, -480.00, 319.50, 239.50
ICL_WIDTH, ICL_HEIGHT = 640, 480
FLIP_CAMERA_Y = np.diag([1.0, -1.0, 1.0, 1.0])  # F: POV-Ray camera (y up) <-> OpenCV camera (y down)
MIRROR_WORLD_X = np.diag([-1.0, 1.0, 1.0, 1.0])  # M: POV-Ray world <-> living-room.obj frame


def icl_intrinsics_opencv() -> np.ndarray:
    """The published K in the OpenCV convention: fy = -ICL_FY = +480 (its sign moved into the pose)."""
    return np.array([[ICL_FX, 0.0, ICL_CX], [0.0, -ICL_FY, ICL_CY], [0.0, 0.0, 1.0]])


def sim_to_opencv(c2w_sim: np.ndarray) -> np.ndarray:
    """`.gt.sim` poses (N,4,4; y-up camera, POV-Ray world) -> OpenCV c2w in living-room.obj's frame."""
    return MIRROR_WORLD_X @ c2w_sim @ FLIP_CAMERA_Y


def opencv_to_sim(c2w: np.ndarray) -> np.ndarray:
    """Inverse of sim_to_opencv (both matrices are their own inverse)."""
    return MIRROR_WORLD_X @ c2w @ FLIP_CAMERA_Y


def read_sim_poses(path: Path) -> np.ndarray:
    """(N, 4, 4) from a `.gt.sim` file: rows of 4 numbers, 3 rows per frame."""
    try:
        rows = np.loadtxt(path, ndmin=2)
    except Exception as exc:  # noqa: BLE001
        raise SceneError(f"{path}: cannot be read as rows of numbers ({exc})") from None
    if rows.shape[1] != 4 or rows.shape[0] % 3 != 0:
        raise SceneError(f"{path}: a .gt.sim file has 3 rows of 4 numbers per frame, got {rows.shape[0]} rows "
                         f"of {rows.shape[1]}")
    out = np.repeat(np.eye(4)[None], rows.shape[0] // 3, axis=0)
    out[:, :3, :] = rows.reshape(-1, 3, 4)
    return out


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (qx, qy, qz, qw; TUM order) -> (N, 3, 3) rotations."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


def read_tum_poses(path: Path) -> np.ndarray:
    """(N, 4, 4) c2w from a TUM trajectory (`timestamp tx ty tz qx qy qz qw`, '#' comments)."""
    try:
        rows = np.loadtxt(path, ndmin=2, comments="#")
    except Exception as exc:  # noqa: BLE001
        raise SceneError(f"{path}: cannot be read as a TUM trajectory ({exc})") from None
    if rows.shape[1] != 8:
        raise SceneError(f"{path}: a TUM trajectory has 8 numbers per line (timestamp tx ty tz qx qy qz qw), "
                         f"got {rows.shape[1]}")
    bad = np.nonzero(~np.all(np.isfinite(rows), axis=1) | (np.linalg.norm(rows[:, 4:], axis=1) < 1e-8))[0]
    if len(bad):
        raise SceneError(f"{path}: non-finite pose or zero quaternion on line {bad[0] + 1}")
    out = np.repeat(np.eye(4)[None], len(rows), axis=0)
    out[:, :3, :3] = quaternion_to_matrix(rows[:, 4:])
    out[:, :3, 3] = rows[:, 1:4]
    return out


def find_pose_file(root: Path, pose_format: str) -> Path:
    """The trajectory's `*.gt.sim` or `*.gt.freiburg` file (exactly one)."""
    pattern = {"sim": "*.gt.sim", "freiburg": "*.gt.freiburg"}.get(pose_format)
    if pattern is None:
        raise SceneError(f"pose_format must be 'sim' or 'freiburg', got {pose_format!r}")
    found = sorted(root.glob(pattern))
    if len(found) != 1:
        raise SceneError(f"{root}: expected one {pattern} trajectory file, found {len(found)} "
                         f"({', '.join(p.name for p in found) or 'none'})")
    return found[0]


def count_mismatch(pose_path: Path, num_poses: int, rgb_dir: Path, rgb_all: list[Path]) -> str:
    """'<poses>: N poses but M images in <rgb dir>', naming the frames 0..N-1 that have no image and the
    images that have no pose (frames are numbered by file name)."""
    names = {p.name for p in rgb_all}
    expected = {f"{i}.png" for i in range(num_poses)}
    absent = sorted(expected - names, key=lambda n: natural_key(Path(n)))
    surplus = sorted(names - expected, key=lambda n: natural_key(Path(n)))
    msg = f"{pose_path}: {num_poses} poses but {len(rgb_all)} images in {rgb_dir}"
    if absent:
        msg += f"; missing image{'s' if len(absent) > 1 else ''} {list_names(absent)}"
    if surplus:
        msg += f"; image{'s' if len(surplus) > 1 else ''} without a pose: {list_names(surplus)}"
    return msg


def prior_files(root: Path, folder: Path, rgb: list[Path], rgb_all: list[Path], what: str) -> list[Path]:
    """`folder/<frame>.npy` for each image in rgb, checked to exist; when some are missing, one SceneError
    names them, and names the .npy files there that belong to no image (a naming mismatch, say)."""
    expected = [(folder / f"{p.stem}.npy", f"rgb/{p.name}") for p in rgb]
    missing = [(f, owner) for f, owner in expected if not f.is_file()]
    if missing:
        stems = {p.stem for p in rgb_all}
        unpaired = [(f, f"rgb/{f.stem}.png") for f in sorted(folder.glob("*.npy"), key=natural_key)
                    if f.stem not in stems]
        require_paired(what, missing, len(expected), unpaired, root)
    return [f for f, _ in expected]


def read_icl(
    root: str | Path,
    name: str | None = None,
    pose_format: str = "sim",
    pose_file: str | Path | None = None,
    normal_dir: str = "normal",
    depth_dir: str | None = None,
    frame_stride: int = 1,
    max_frames: int | None = None,
    norm_margin: float = 3.0,
    pose_to_world: Sequence[Sequence[float]] | None = None,
    gt_mesh: str | Path | None = None,
) -> Scene:
    """Load one ICL-NUIM trajectory folder into a validated Scene (conventions in the module docstring)."""
    root = Path(root)
    require_dir(root, "ICL-NUIM trajectory folder")
    rgb_dir = require_dir(root / "rgb", "rgb/ folder of the trajectory (0.png, 1.png, ...)")
    rgb_all = sorted(rgb_dir.glob("*.png"), key=natural_key)
    if not rgb_all:
        raise SceneError(f"{rgb_dir}: no .png images found")
    pose_path = require_file(Path(pose_file), "trajectory file") if pose_file else find_pose_file(root, pose_format)
    poses = read_sim_poses(pose_path) if pose_format == "sim" else read_tum_poses(pose_path)
    if len(poses) != len(rgb_all):
        raise SceneError(count_mismatch(pose_path, len(poses), rgb_dir, rgb_all))
    if frame_stride < 1:
        raise SceneError(f"frame_stride must be >= 1, got {frame_stride}")
    keep = np.arange(0, len(rgb_all), frame_stride)[:max_frames]
    rgb = [rgb_all[i] for i in keep]
    poses = poses[keep]
    for i, k in enumerate(keep):
        check_pose(poses[i], f"{pose_path} (frame {k})")
    if pose_format == "sim":
        c2w = sim_to_opencv(poses)
    else:
        align = np.eye(4) if pose_to_world is None else np.array([[float(x) for x in row] for row in pose_to_world])
        if align.shape != (4, 4) or not np.all(np.isfinite(align)):
            raise SceneError(f"pose_to_world must be a finite 4x4 matrix, got shape {align.shape}")
        c2w = align @ poses
        for i, k in enumerate(keep):
            check_pose(c2w[i], f"{pose_path} (frame {k}, after pose_to_world)")
    prior_dir = require_dir(root / normal_dir, f"normal prior folder ({normal_dir}/<frame>.npy, see docs/datasets.md)")
    normal_files = prior_files(root, prior_dir, rgb, rgb_all, "normal prior")
    depth_files = []
    if depth_dir:
        depth_root = require_dir(root / depth_dir, f"depth prior folder ({depth_dir}/<frame>.npy, dataset depth_dir)")
        depth_files = prior_files(root, depth_root, rgb, rgb_all, "depth prior")

    images = load_images(rgb)
    h, w = images.shape[1:3]
    K = icl_intrinsics_opencv()
    if (h, w) != (ICL_HEIGHT, ICL_WIDTH):  # resized copies: scale the published intrinsics
        sx, sy = w / ICL_WIDTH, h / ICL_HEIGHT
        K = np.array([[ICL_FX * sx, 0, (ICL_CX + 0.5) * sx - 0.5], [0, -ICL_FY * sy, (ICL_CY + 0.5) * sy - 0.5],
                      [0, 0, 1.0]])
    normals, stats = load_normals(normal_files, h, w)
    depths = load_depths(depth_files, h, w) if depth_files else None
    scale_mat = monosdf_normalization(c2w[:, :3, 3], margin=norm_margin)
    gt = Path(gt_mesh) if gt_mesh is not None else None
    if gt is not None:
        require_file(gt, "GT mesh living-room.obj (from living_room_obj_mtl.tar.gz)")
    return Scene(
        name=name or root.name,
        images=images,
        normals=normals,
        K=np.repeat(K[None], len(rgb), axis=0).astype(np.float32),
        c2w=to_normalized(c2w, scale_mat).astype(np.float32),
        scale_mat=scale_mat,
        depths=depths,
        gt_mesh_path=gt,
        root=root,
        extras={"format": "icl", "frames": [p.name for p in rgb], "pose_file": str(pose_path), **stats},
    )


def write_icl(scene: Scene, root: str | Path, trajectory: int = 0, depth_dir: str | None = None) -> Path:
    """Write a Scene as an ICL-NUIM trajectory folder with a `.gt.sim` file and normal priors.

    The scene's metric cameras are converted back to ICL's y-up, POV-Ray-world convention, so that
    read_icl(root) recovers them; its K must be ICL's (fx 481.2, fy 480, 640x480, or scaled).
    """
    root = Path(root)
    (root / "rgb").mkdir(parents=True, exist_ok=True)
    (root / "normal").mkdir(exist_ok=True)
    sim = opencv_to_sim(scene.c2w_world())
    rows = sim[:, :3, :].reshape(-1, 4)
    np.savetxt(root / f"livingRoom{trajectory}.gt.sim", rows, fmt="%.9f")
    for i in range(scene.num_images):
        rgb = np.clip(np.round(scene.images[i] * 255.0), 0, 255).astype(np.uint8)
        cv2.imwrite(str(root / "rgb" / f"{i}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        np.save(root / "normal" / f"{i}.npy", (scene.normals[i].transpose(2, 0, 1) * 0.5 + 0.5).astype(np.float32))
        if depth_dir and scene.depths is not None:
            (root / depth_dir).mkdir(exist_ok=True)
            np.save(root / depth_dir / f"{i}.npy", scene.depths[i].astype(np.float32))
    return root
