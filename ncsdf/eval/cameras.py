"""Evaluation cameras (metric world, OpenCV axes) and loaders for the two scene layouts."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ncsdf.data.scene import Scene
from ncsdf.eval.io import MeshEvalError


@dataclass
class EvalCameras:
    """Pinhole cameras for rendering/culling: K (N,3,3) and c2w (N,4,4) in metric world, one image size."""

    K: np.ndarray
    c2w: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=np.float64)
        self.c2w = np.asarray(self.c2w, dtype=np.float64)
        if self.K.ndim == 2:
            self.K = np.repeat(self.K[None], len(self.c2w), axis=0)
        if self.c2w.ndim != 3 or self.c2w.shape[1:] != (4, 4) or self.K.shape != (len(self.c2w), 3, 3):
            raise ValueError(f"EvalCameras needs K (N,3,3) and c2w (N,4,4), got {self.K.shape} and {self.c2w.shape}")
        if len(self.c2w) == 0:
            raise ValueError("EvalCameras has no cameras")

    def __len__(self) -> int:
        return int(self.c2w.shape[0])


def _frame_number(path: Path) -> tuple[int, str]:
    m = re.search(r"\d+", path.stem)
    return (int(m.group()) if m else -1, path.stem)


def load_scannet_cameras(root: str | Path, stride: int = 10, width: int = 1296, height: int = 968) -> EvalCameras:
    """ScanNet layout: `pose/<frame>.txt` (4x4 c2w, metric, OpenCV) and `intrinsic/intrinsic_color.txt`.

    As in the MonoSDF / ManhattanSDF evaluation, every `stride`-th frame (in frame-number order) is
    taken and frames whose pose is not finite (ScanNet marks lost tracking with -inf) are dropped.
    """
    root = Path(root)
    pose_dir, k_file = root / "pose", root / "intrinsic" / "intrinsic_color.txt"
    if not pose_dir.is_dir():
        raise MeshEvalError(f"{pose_dir}: missing pose directory (ScanNet layout pose/*.txt)")
    if not k_file.is_file():
        raise MeshEvalError(f"{k_file}: missing colour intrinsics file")
    try:
        K4 = np.loadtxt(k_file)
    except Exception as exc:  # noqa: BLE001
        raise MeshEvalError(f"{k_file}: cannot be read as a matrix ({exc})") from None
    if K4.shape not in ((4, 4), (3, 3)) or not np.all(np.isfinite(K4)):
        raise MeshEvalError(f"{k_file}: intrinsics must be a finite 4x4 or 3x3 matrix, got shape {K4.shape}")
    files = sorted(pose_dir.glob("*.txt"), key=_frame_number)[::stride]
    poses = []
    for f in files:
        try:
            pose = np.loadtxt(f)
        except Exception as exc:  # noqa: BLE001
            raise MeshEvalError(f"{f}: cannot be read as a 4x4 pose ({exc})") from None
        if pose.shape != (4, 4):
            raise MeshEvalError(f"{f}: pose must be 4x4, got shape {pose.shape}")
        if np.all(np.isfinite(pose)):
            poses.append(pose)
    if not poses:
        raise MeshEvalError(f"{pose_dir}: no finite poses among {len(files)} selected frames")
    return EvalCameras(K=K4[:3, :3], c2w=np.stack(poses), width=width, height=height)


def cameras_from_scene(scene: Scene) -> EvalCameras:
    """The scene's own cameras in metric world at the image resolution."""
    return EvalCameras(K=scene.K.astype(np.float64), c2w=scene.c2w_world(), width=scene.width, height=scene.height)


def load_monosdf_cameras(root: str | Path) -> EvalCameras:
    """A MonoSDF-format scene folder (cameras.npz + images), via the project's reader."""
    from ncsdf.data.readers.monosdf import read_monosdf

    return cameras_from_scene(read_monosdf(root, load_depth=False))


def load_cameras(root: str | Path, protocol: str, stride: int = 10, width: int = 1296, height: int = 968) -> EvalCameras:
    """Pick the layout: ScanNet (`pose/`) for monosdf or when present, else MonoSDF (`cameras.npz`)."""
    root = Path(root)
    if not root.is_dir():
        raise MeshEvalError(f"{root}: scene directory does not exist")
    if (root / "pose").is_dir():
        return load_scannet_cameras(root, stride, width, height)
    if (root / "cameras.npz").is_file():
        if protocol == "monosdf":
            raise MeshEvalError(f"{root}: the monosdf protocol needs a ScanNet-layout folder (pose/*.txt, intrinsic/)")
        return load_monosdf_cameras(root)
    raise MeshEvalError(f"{root}: neither a ScanNet layout (pose/) nor a MonoSDF layout (cameras.npz)")
