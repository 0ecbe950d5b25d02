"""Mesh evaluation: Atlas metrics, the none / monosdf / visibility protocols, the `ncsdf-eval` command."""

from ncsdf.eval.cameras import EvalCameras, cameras_from_scene, load_cameras, load_scannet_cameras
from ncsdf.eval.io import MeshEvalError, load_mesh
from ncsdf.eval.metrics import compute_metrics
from ncsdf.eval.points import PointSet, make_points, voxel_downsample
from ncsdf.eval.protocols import PROTOCOLS, EvalResult, EvalSettings, evaluate_meshes

__all__ = [
    "EvalCameras", "EvalResult", "EvalSettings", "MeshEvalError", "PROTOCOLS", "PointSet", "cameras_from_scene",
    "compute_metrics", "evaluate_meshes", "load_cameras", "load_mesh", "load_scannet_cameras", "make_points",
    "voxel_downsample",
]
