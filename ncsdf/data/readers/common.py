"""Pieces every reader shares: file checks, threaded frame decoding into preallocated arrays, normal
and depth prior decoding with validation, and MonoSDF's camera-centre normalisation."""

from __future__ import annotations

import os
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np

from ncsdf.data.scene import SceneError

# Tolerances of a normal prior file: values within [0, 1] (MonoSDF encoding) up to this slack, and
# decoded vectors within this distance of unit length before they are renormalised.
RANGE_SLACK = 1e-3
UNIT_TOLERANCE = 0.05


def natural_key(path: Path) -> tuple:
    """Sort key that orders `2.png` before `10.png` (ICL-NUIM and TUM name frames by number)."""
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name))


def require_file(path: Path, what: str) -> Path:
    """The path, or a SceneError saying which file is missing and what it should hold."""
    if not path.is_file():
        raise SceneError(f"{path}: missing {what}")
    return path


def require_dir(path: Path, what: str) -> Path:
    if not path.is_dir():
        raise SceneError(f"{path}: missing {what}")
    return path


# At most this many file names are listed in one error message; the rest are counted.
MAX_LISTED = 10


def list_names(names: Sequence[str], limit: int = MAX_LISTED) -> str:
    """'a, b, c' for up to `limit` names, then 'and N more'."""
    names = list(names)
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def short_name(path: Path, root: Path | None = None) -> str:
    """The path relative to root where it lies under it, else its file name."""
    if root is not None:
        try:
            return str(path.relative_to(root))
        except ValueError:
            pass
    return path.name


def pairing_error(what: str, missing: Sequence[tuple[Path, str]], total: int,
                  unpaired: Sequence[tuple[Path, str]] = (), root: Path | None = None) -> SceneError | None:
    """One-line SceneError naming the files of one kind (`what`, e.g. "normal prior") that do not pair up.

    missing:  (expected path, the image or frame it belongs to) of each file that is not there;
    unpaired: (path, the image it would belong to) of each file that has no image;
    total:    how many files of this kind were expected (for "k of total").
    The message starts with the first offending path, `<path>: <problem>`, then lists up to
    MAX_LISTED names of each sort; None when nothing is missing or unpaired.
    """
    if not missing and not unpaired:
        return None
    parts = []
    if missing:
        path, owner = missing[0]
        parts.append(f"{path}: missing {what} for {owner}")
        if len(missing) > 1:
            parts.append(f"{len(missing)} of {total} {what} files are missing: "
                         f"{list_names([short_name(p, root) for p, _ in missing])}")
    else:
        path, owner = unpaired[0]
        parts.append(f"{path}: {what} has no image ({owner} not found)")
    if unpaired and (missing or len(unpaired) > 1):
        parts.append(f"{len(unpaired)} {what} file{'s' if len(unpaired) > 1 else ''} without an image: "
                     f"{list_names([f'{short_name(p, root)} (no {o})' for p, o in unpaired])}")
    return SceneError("; ".join(parts))


def require_paired(what: str, missing: Sequence[tuple[Path, str]], total: int,
                   unpaired: Sequence[tuple[Path, str]] = (), root: Path | None = None) -> None:
    """Raise pairing_error(...) when any file is missing or unpaired."""
    err = pairing_error(what, missing, total, unpaired, root)
    if err is not None:
        raise err


def require_files(what: str, expected: Sequence[tuple[Path, str]], root: Path | None = None) -> list[Path]:
    """The expected paths, after checking that all of them exist; else one SceneError naming the missing
    ones (expected: (path, the image or frame it belongs to))."""
    require_paired(what, [(p, o) for p, o in expected if not p.is_file()], len(expected), root=root)
    return [p for p, _ in expected]


def num_workers() -> int:
    """Decoder threads: cv2 and numpy release the GIL while decoding, so a few threads per core help."""
    return max(1, min(8, 2 * (os.cpu_count() or 1)))


def parallel_fill(out: np.ndarray, paths: Sequence[Path], load: Callable[[Path], np.ndarray]) -> None:
    """out[i] = load(paths[i]) on a thread pool; the first failing file's error is raised."""

    def one(i: int) -> None:
        out[i] = load(paths[i])

    with ThreadPoolExecutor(max_workers=num_workers()) as pool:
        for _ in pool.map(one, range(len(paths))):
            pass


def read_image_u8(path: Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB; alpha is dropped, grey is expanded."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SceneError(f"{path}: cannot be read as an image (missing or not a PNG/JPEG)")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def image_size(path: Path) -> tuple[int, int]:
    """(H, W) of an image file."""
    return read_image_u8(path).shape[:2]


def load_images(paths: Sequence[Path]) -> np.ndarray:
    """All images as one (N, H, W, 3) float32 array in [0, 1]; every image must have the first one's size."""
    h, w = image_size(paths[0])
    out = np.empty((len(paths), h, w, 3), dtype=np.float32)

    def load(path: Path) -> np.ndarray:
        img = read_image_u8(path)
        if img.shape[:2] != (h, w):
            raise SceneError(f"{path}: image size {img.shape[0]}x{img.shape[1]} (HxW) differs from "
                             f"{paths[0].name} ({h}x{w})")
        return img.astype(np.float32) * np.float32(1.0 / 255.0)

    parallel_fill(out, paths, load)
    return out


def load_npy(path: Path, what: str) -> np.ndarray:
    if not path.is_file():
        raise SceneError(f"{path}: missing {what}")
    for attempt in range(3):
        try:
            return np.load(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable file gets one clear message
            # CPython < 3.11.8 can fail ast.literal_eval (np.load's header parser) spuriously when threads
            # parse at once ("AST constructor recursion depth mismatch"): a retry reads the file.
            if "recursion depth mismatch" not in str(exc) or attempt == 2:
                raise SceneError(f"{path}: cannot be read as a .npy array ({exc})") from None


def decode_monosdf_normal(raw: np.ndarray, path: Path, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """A (3, H, W) [0, 1] prior -> ((H, W, 3) unit vectors, (H, W) norms before renormalising)."""
    if raw.shape != (3, height, width):
        hint = " (that is (H,W,3); MonoSDF files are channel-first)" if raw.shape == (height, width, 3) else ""
        raise SceneError(f"{path}: normal prior must have shape (3, {height}, {width}), got {raw.shape}{hint}")
    if not np.all(np.isfinite(raw)):
        raise SceneError(f"{path}: normal prior has non-finite values")
    lo, hi = float(raw.min()), float(raw.max())
    if lo < -RANGE_SLACK or hi > 1 + RANGE_SLACK:
        raise SceneError(
            f"{path}: normal prior values must lie in [0, 1] (files store n*0.5+0.5), got range {lo:.3f}..{hi:.3f}"
            + ("; it looks like raw [-1, 1] vectors" if lo < -0.5 else "")
        )
    normal = raw.transpose(1, 2, 0).astype(np.float32) * 2.0 - 1.0
    norm = np.linalg.norm(normal, axis=-1)
    if np.abs(norm - 1.0).max() > UNIT_TOLERANCE:
        raise SceneError(f"{path}: normal prior vectors are not unit length (norms {norm.min():.3f}..{norm.max():.3f}, "
                         f"mean {norm.mean():.3f}; tolerance {UNIT_TOLERANCE})")
    return normal / np.maximum(norm, 1e-8)[..., None], norm


def load_normals(paths: Sequence[Path], height: int, width: int) -> tuple[np.ndarray, dict]:
    """MonoSDF-encoded normal priors -> (N, H, W, 3) unit vectors, plus statistics of the decoded
    vectors before renormalising (mean/min/max norm) for ncsdf-check-data."""
    out = np.empty((len(paths), height, width, 3), dtype=np.float32)
    stats = np.empty((len(paths), 4))

    def load(i: int) -> None:
        normal, norm = decode_monosdf_normal(load_npy(paths[i], "normal prior"), paths[i], height, width)
        out[i] = normal
        stats[i] = (norm.min(), norm.max(), norm.sum(dtype=np.float64), norm.size)

    with ThreadPoolExecutor(max_workers=num_workers()) as pool:
        for _ in pool.map(load, range(len(paths))):
            pass
    summary = {"normal_norm_mean": float(stats[:, 2].sum() / stats[:, 3].sum()),
               "normal_norm_min": float(stats[:, 0].min()), "normal_norm_max": float(stats[:, 1].max())}
    return out, summary


def load_depths(paths: Sequence[Path], height: int, width: int) -> np.ndarray:
    """Monocular depth priors (unknown scale and shift) as (N, H, W) float32; (1, H, W) files accepted."""
    out = np.empty((len(paths), height, width), dtype=np.float32)

    def load(path: Path) -> np.ndarray:
        d = load_npy(path, "depth prior")
        if d.ndim == 3 and d.shape[0] == 1:
            d = d[0]
        if d.shape != (height, width):
            raise SceneError(f"{path}: depth prior must have shape ({height}, {width}), got {d.shape}")
        if not np.all(np.isfinite(d)):
            raise SceneError(f"{path}: depth prior has non-finite values")
        return d

    parallel_fill(out, paths, load)
    return out


def check_pose(c2w: np.ndarray, where: str, tol: float = 1e-3) -> None:
    """A finite 4x4 rigid camera-to-world: orthonormal rotation with det +1 and last row 0 0 0 1."""
    if c2w.shape != (4, 4):
        raise SceneError(f"{where}: pose must be 4x4, got shape {c2w.shape}")
    if not np.all(np.isfinite(c2w)):
        raise SceneError(f"{where}: pose has non-finite values")
    R = c2w[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > tol or np.linalg.det(R) < 0 or np.abs(c2w[3] - [0, 0, 0, 1]).max() > tol:
        raise SceneError(f"{where}: pose is not a rigid camera-to-world (rotation must be orthonormal with det +1, "
                         f"det={np.linalg.det(R):.4f})")


def check_intrinsics(K: np.ndarray, where: str) -> np.ndarray:
    """A finite pinhole K (3x3, or the 3x3 block of a 4x4) with positive focal lengths."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape == (4, 4):
        K = K[:3, :3]
    if K.shape != (3, 3):
        raise SceneError(f"{where}: intrinsics must be 3x3 (or 4x4), got shape {K.shape}")
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-6:
        raise SceneError(f"{where}: intrinsics must be finite with fx, fy > 0 and K[2,2] = 1, got "
                         f"fx={K[0, 0]}, fy={K[1, 1]}, K[2,2]={K[2, 2]}")
    return K


def monosdf_normalization(centers: np.ndarray, margin: float = 3.0, radius: float = 1.0) -> np.ndarray:
    """MonoSDF's scale_mat (normalized -> metric) from metric camera centres (N, 3).

    As in MonoSDF's scannet_to_monosdf.py: centre = midpoint of the centres' bounding box,
    scale = 2 / (largest box side + margin); x_norm = (x - centre) * scale, so x = x_norm / scale + centre.
    `radius` scales the target cube ([-radius, radius]^3); MonoSDF uses 1 (scale 2 / (extent + 3)).
    """
    if len(centers) == 0 or not np.all(np.isfinite(centers)):
        raise SceneError("cannot normalise the scene: camera centres are missing or non-finite")
    lo, hi = centers.min(axis=0), centers.max(axis=0)
    center = (lo + hi) / 2.0
    scale = 2.0 * radius / (float(np.max(hi - lo)) + margin)
    scale_mat = np.eye(4)
    scale_mat[:3, :3] /= scale
    scale_mat[:3, 3] = center
    return scale_mat


def to_normalized(c2w_metric: np.ndarray, scale_mat: np.ndarray) -> np.ndarray:
    """Metric camera-to-world (N,4,4) -> normalized frame: rotation unchanged, centre mapped by inv(scale_mat)."""
    inv = np.linalg.inv(scale_mat)
    out = c2w_metric.copy()
    s = np.cbrt(abs(np.linalg.det(scale_mat[:3, :3])))
    out[:, :3, :3] = (inv[:3, :3] * s) @ c2w_metric[:, :3, :3]
    out[:, :3, 3] = c2w_metric[:, :3, 3] @ inv[:3, :3].T + inv[:3, 3]
    return out
