"""The three evaluation protocols and `evaluate_meshes`, which runs one and scores it."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import trimesh
from threadpoolctl import threadpool_limits

from ncsdf.eval.cameras import EvalCameras
from ncsdf.eval.cull import visible_mask
from ncsdf.eval.io import MeshEvalError, check_mesh
from ncsdf.eval.metrics import compute_metrics, nearest
from ncsdf.eval.points import POINT_SETS, PointSet, check_vertex_sampling, make_points
from ncsdf.eval.refuse import refuse_mesh
from ncsdf.eval.rasterize import DepthRasterizer

PROTOCOLS = ("none", "monosdf", "visibility")
DEFAULT_POINTS = {"none": "vertices", "monosdf": "vertices", "visibility": "surface"}


@dataclass
class EvalSettings:
    """The protocol, its point set and threshold, and every protocol parameter (the papers' defaults).

    `points: None` means the protocol's own point set (`DEFAULT_POINTS`)."""

    protocol: str = "none"
    threshold: float = 0.05
    points: str | None = None
    voxel_size: float = 0.02  # `vertices` down-sampling
    num_surface_points: int = 200_000  # `surface` sample count
    seed: int = 0
    near: float = 0.05  # near plane for depth rendering (monosdf, visibility)
    frame_stride: int = 10  # monosdf: every n-th ScanNet frame
    width: int = 1296  # monosdf: ScanNet colour resolution
    height: int = 968
    tsdf_voxel: float = 0.01
    tsdf_trunc: float = 0.03
    depth_trunc: float = 5.0
    cull_backfaces: bool = True  # monosdf renders only faces that face the camera
    half_pixel_shift: bool = True  # monosdf: render pixel (u, v) at (u+0.5, v+0.5), fuse at (u, v), as MonoSDF's script
    depth_tolerance: float = 0.02  # visibility: how far behind the rendered depth still counts as seen
    visibility_cull_backfaces: bool = False  # visibility: render both sides (any method's winding)
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r}; expected one of {PROTOCOLS}")
        if self.points is not None and self.points not in POINT_SETS:
            raise ValueError(f"unknown point set {self.points!r}; expected one of {POINT_SETS}")
        if not self.threshold > 0:
            raise ValueError(f"threshold must be positive, got {self.threshold}")

    @property
    def point_set(self) -> str:
        return self.points or DEFAULT_POINTS[self.protocol]

    def gt_needs_faces(self) -> bool:
        """Surface samples and visibility culling need triangles; vertex sets do not."""
        return self.point_set == "surface" or self.protocol == "visibility"

    def pred_needs_faces(self) -> bool:
        """As the GT, and monosdf re-fuses the prediction from its rendered depth."""
        return self.gt_needs_faces() or self.protocol == "monosdf"

    def params(self, protocol: str, points: str) -> dict:
        """The parameters that define `protocol` with `points`, for metrics.json."""
        p = {"points": points}
        p.update({"voxel_size": self.voxel_size} if points == "vertices"
                 else {"num_surface_points": self.num_surface_points, "seed": self.seed})
        if protocol == "monosdf":
            p.update(frame_stride=self.frame_stride, width=self.width, height=self.height, near=self.near,
                     tsdf_voxel=self.tsdf_voxel, tsdf_trunc=self.tsdf_trunc, depth_trunc=self.depth_trunc,
                     cull_backfaces=self.cull_backfaces, half_pixel_shift=self.half_pixel_shift)
        elif protocol == "visibility":
            p.update(near=self.near, depth_tolerance=self.depth_tolerance,
                     cull_backfaces=self.visibility_cull_backfaces)
        return p


@dataclass
class EvalResult:
    """Metrics plus what the pictures need: the compared meshes, point sets and distances."""

    metrics: dict
    protocol: str
    params: dict
    pred_mesh: trimesh.Trimesh
    gt_mesh: trimesh.Trimesh
    pred_points: PointSet
    gt_points: PointSet
    d_pred: np.ndarray
    d_gt: np.ndarray
    pred_vertex_keep: np.ndarray | None = None  # visibility: which mesh vertices survive culling
    gt_vertex_keep: np.ndarray | None = None
    timings: dict = field(default_factory=dict)

    def vertex_distances(self) -> tuple[np.ndarray, np.ndarray]:
        """Distance of every pred vertex to the GT points and of every GT vertex to the pred points."""
        return nearest(self.pred_mesh.vertices, self.gt_points.points)[0], \
            nearest(self.gt_mesh.vertices, self.pred_points.points)[0]

    def to_json(self) -> dict:
        return {**self.metrics, "protocol": self.protocol, "params": self.params, "timings_s": self.timings}


def _visible(mesh: trimesh.Trimesh, pts: PointSet, cameras: EvalCameras, s: EvalSettings, with_vertices: bool):
    rasterizer = DepthRasterizer(mesh, s.device)
    extra = [np.asarray(mesh.vertices)] if with_vertices else None
    masks = visible_mask(pts.points, rasterizer, cameras, s.near, s.depth_tolerance,
                         s.visibility_cull_backfaces, extra)
    return pts.subset(masks[0]), (masks[1] if with_vertices else None)


@threadpool_limits.wrap(limits=1, user_api="blas")
def evaluate_meshes(pred: trimesh.Trimesh, gt: trimesh.Trimesh, settings: EvalSettings | None = None,
                    cameras: EvalCameras | None = None, vertex_masks: bool = False) -> EvalResult:
    """Run `settings.protocol` on two metric-world meshes and compute the metrics.

    `vertex_masks` also computes per-vertex visibility (for coloured meshes). Numpy's BLAS runs on one
    thread meanwhile: the protocols alternate numpy and torch work per camera, and OpenBLAS's threads,
    spinning after each numpy product, took the cores from torch's (the culling ran 2-3x slower).
    """
    s = settings or EvalSettings()
    protocol, points, threshold = s.protocol, s.point_set, s.threshold
    if protocol != "none" and cameras is None:
        raise MeshEvalError(f"protocol {protocol!r} needs evaluation cameras (a scene folder)")
    timings, t0 = {}, time.perf_counter()
    pred_keep = gt_keep = None
    if protocol == "monosdf":
        pred = refuse_mesh(pred, cameras, s.near, s.tsdf_voxel, s.tsdf_trunc, s.depth_trunc, s.cull_backfaces,
                           s.device, s.half_pixel_shift)
        if len(pred.vertices) == 0:
            raise MeshEvalError("monosdf protocol: the re-fused prediction is empty (no surface seen by any "
                                "evaluation camera within the depth cut-off)")
        timings["refuse"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    check_mesh(pred, "predicted mesh", s.gt_needs_faces())
    check_mesh(gt, "GT mesh", s.gt_needs_faces())
    if points == "vertices":
        check_vertex_sampling(pred, "predicted mesh", s.voxel_size)
        check_vertex_sampling(gt, "GT mesh", s.voxel_size)
    pred_pts = make_points(pred, points, s.voxel_size, s.num_surface_points, s.seed)
    gt_pts = make_points(gt, points, s.voxel_size, s.num_surface_points, s.seed + 1)
    timings["points"] = time.perf_counter() - t1
    if protocol == "visibility":
        t2 = time.perf_counter()
        pred_pts, pred_keep = _visible(pred, pred_pts, cameras, s, vertex_masks)
        gt_pts, gt_keep = _visible(gt, gt_pts, cameras, s, vertex_masks)
        for name, p in (("predicted", pred_pts), ("GT", gt_pts)):
            if len(p) == 0:
                raise MeshEvalError(f"visibility protocol: no {name} point is visible from any evaluation camera")
        timings["cull"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    metrics, d_pred, d_gt = compute_metrics(pred_pts, gt_pts, threshold)
    timings["metrics"] = time.perf_counter() - t3
    timings["total"] = time.perf_counter() - t0
    return EvalResult(metrics, protocol, s.params(protocol, points), pred, gt, pred_pts, gt_pts, d_pred, d_gt,
                      pred_keep, gt_keep, timings)

