"""The in-memory scene every reader produces and every DataModule consumes (frames and encodings: docs/conventions.md)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class SceneError(ValueError):
    """Bad input data: the message names the file and the problem, and is meant to be the last
    line a user sees."""


@dataclass
class Scene:
    """Posed images with monocular normal priors in the normalized frame.

    images:    (N, H, W, 3) float32 in [0, 1]
    normals:   (N, H, W, 3) float32 unit vectors in each image's camera frame (OpenCV axes)
    K:         (N, 3, 3) intrinsics at the training resolution
    c2w:       (N, 4, 4) camera-to-world in the normalized frame (scene inside [-1, 1]^3)
    scale_mat: (4, 4) normalized -> metric world
    depths:    optional (N, H, W) monocular depth prior (unknown scale and shift)
    masks:     optional (N, H, W) bool, pixels to train on
    gt_normals, gt_depths: optional exact per-pixel geometry, where the dataset knows it (synthetic
               and analytic rooms): (N, H, W, 3) camera-frame unit normals and (N, H, W) metric
               z-depth (0 where the ray hits nothing); used by analyses (`ncsdf-analyze normals`), never by
               training
    """

    name: str
    images: np.ndarray
    normals: np.ndarray
    K: np.ndarray
    c2w: np.ndarray
    scale_mat: np.ndarray
    depths: np.ndarray | None = None
    masks: np.ndarray | None = None
    gt_normals: np.ndarray | None = None
    gt_depths: np.ndarray | None = None
    gt_mesh_path: Path | None = None
    eval_cameras_path: Path | None = None
    root: Path | None = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def num_images(self) -> int:
        return int(self.images.shape[0])

    @property
    def height(self) -> int:
        return int(self.images.shape[1])

    @property
    def width(self) -> int:
        return int(self.images.shape[2])

    def validate(self) -> None:
        """Check shapes, ranges and finiteness; raise SceneError naming the scene and the problem."""
        where = str(self.root) if self.root is not None else self.name
        if self.images.ndim != 4 or self.images.shape[-1] != 3:
            raise SceneError(f"{where}: images must have shape (N,H,W,3), got {self.images.shape}")
        n, h, w, _ = self.images.shape
        if n == 0:
            raise SceneError(f"{where}: the scene has no images")
        if self.normals.shape != (n, h, w, 3):
            raise SceneError(f"{where}: normals must have shape {(n, h, w, 3)}, got {self.normals.shape}")
        if self.K.shape != (n, 3, 3):
            raise SceneError(f"{where}: K must have shape {(n, 3, 3)}, got {self.K.shape}")
        if self.c2w.shape != (n, 4, 4):
            raise SceneError(f"{where}: c2w must have shape {(n, 4, 4)}, got {self.c2w.shape}")
        if self.scale_mat.shape != (4, 4):
            raise SceneError(f"{where}: scale_mat must have shape (4,4), got {self.scale_mat.shape}")
        for label, arr in (("K", self.K), ("c2w", self.c2w), ("scale_mat", self.scale_mat)):
            if not np.all(np.isfinite(arr)):
                bad = np.unique(np.nonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)))[0]) if arr.ndim == 3 else []
                raise SceneError(f"{where}: {label} has non-finite values (entries {list(bad)[:10]})")
        if self.depths is not None and self.depths.shape != (n, h, w):
            raise SceneError(f"{where}: depths must have shape {(n, h, w)}, got {self.depths.shape}")
        if self.masks is not None and self.masks.shape != (n, h, w):
            raise SceneError(f"{where}: masks must have shape {(n, h, w)}, got {self.masks.shape}")
        if self.gt_normals is not None and self.gt_normals.shape != (n, h, w, 3):
            raise SceneError(f"{where}: gt_normals must have shape {(n, h, w, 3)}, got {self.gt_normals.shape}")
        if self.gt_depths is not None and self.gt_depths.shape != (n, h, w):
            raise SceneError(f"{where}: gt_depths must have shape {(n, h, w)}, got {self.gt_depths.shape}")
        # One image at a time: whole-array temporaries would double the peak memory of a large scene.
        norm_lo, norm_hi = np.inf, -np.inf
        for image, normals in zip(self.images, self.normals):
            if not np.all(np.isfinite(image)) or image.min() < 0 or image.max() > 1:
                raise SceneError(f"{where}: images must be finite and in [0, 1]")
            if not np.all(np.isfinite(normals)):
                raise SceneError(f"{where}: normal priors contain non-finite values")
            norms = np.sqrt(np.einsum("hwc,hwc->hw", normals, normals))
            norm_lo, norm_hi = min(norm_lo, float(norms.min())), max(norm_hi, float(norms.max()))
        if max(abs(norm_lo - 1.0), abs(norm_hi - 1.0)) > 1e-2:
            raise SceneError(
                f"{where}: normal priors must be unit vectors in [-1, 1] (norm range "
                f"{norm_lo:.3f}..{norm_hi:.3f}); MonoSDF files store (3,H,W) in [0,1]"
            )

    def camera_centers_world(self) -> np.ndarray:
        """Camera centres in metric world coordinates, (N, 3)."""
        centers = self.c2w[:, :3, 3]
        return centers @ self.scale_mat[:3, :3].T + self.scale_mat[:3, 3]

    def c2w_world(self) -> np.ndarray:
        """Camera-to-world in metric world coordinates, rotation re-orthonormalised, (N, 4, 4)."""
        out = np.repeat(np.eye(4)[None], self.num_images, axis=0)
        scale = np.cbrt(abs(np.linalg.det(self.scale_mat[:3, :3])))
        out[:, :3, :3] = (self.scale_mat[:3, :3] / scale) @ self.c2w[:, :3, :3]
        out[:, :3, 3] = self.camera_centers_world()
        return out
