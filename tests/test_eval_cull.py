"""Visibility culling: frustum and occlusion against the mesh's own rendered depth."""

import numpy as np
import trimesh
from threadpoolctl import threadpool_info

from ncsdf.eval.cameras import EvalCameras
from ncsdf.eval.cull import visible_mask
from ncsdf.eval.protocols import EvalSettings, evaluate_meshes
from ncsdf.eval.rasterize import DepthRasterizer

K = np.array([[40.0, 0, 31.5], [0, 40.0, 23.5], [0, 0, 1]])


def wall(z: float, half: float = 0.5) -> trimesh.Trimesh:
    v = [[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]]
    return trimesh.Trimesh(np.array(v, float), np.array([[0, 2, 1], [0, 3, 2]]), process=False)


def test_point_behind_wall_is_culled_and_point_in_view_is_kept():
    cams = EvalCameras(K=K, c2w=np.eye(4)[None], width=64, height=48)
    pts = np.array([
        [0.0, 0.0, 2.0],   # behind the wall: occluded
        [0.0, 0.0, 0.5],   # in front of the wall: seen
        [0.1, 0.1, 1.0],   # on the wall: seen
        [0.1, 0.0, 1.01],  # 1 cm behind the wall surface: within the 2 cm tolerance
        [5.0, 0.0, 2.0],   # outside the frustum
        [0.0, 0.0, -1.0],  # behind the camera
        [0.0, 0.0, 0.01],  # closer than the near plane
    ])
    keep = visible_mask(pts, DepthRasterizer(wall(1.0)), cams, near=0.05, tolerance=0.02)[0]
    np.testing.assert_array_equal(keep, [False, True, True, True, False, False, False])


def test_a_second_camera_rescues_an_occluded_point():
    c2w = np.repeat(np.eye(4)[None], 2, 0)
    c2w[1, :3, 3] = [0, 0, 3.0]
    c2w[1, :3, :3] = np.diag([1.0, -1.0, -1.0])  # looking back along -z
    cams = EvalCameras(K=K, c2w=c2w, width=64, height=48)
    keep = visible_mask(np.array([[0.0, 0.0, 2.0]]), DepthRasterizer(wall(1.0)), cams)[0]
    assert keep.tolist() == [True]


def test_visibility_protocol_ignores_unseen_geometry():
    # GT = a visible wall plus a hidden patch behind it; pred = the visible wall only.
    gt = trimesh.util.concatenate([wall(1.0), wall(1.5, 0.2)])
    cams = EvalCameras(K=K, c2w=np.eye(4)[None], width=64, height=48)
    culled = evaluate_meshes(wall(1.0), gt, EvalSettings("visibility", 0.05, num_surface_points=20000), cams).metrics
    plain = evaluate_meshes(wall(1.0), gt, EvalSettings("none", 0.05, "surface", num_surface_points=20000)).metrics
    assert culled["recall"] == 1.0 and culled["prec"] == 1.0
    assert plain["recall"] < 0.9  # the hidden patch (0.16 of 1.16 m^2) counts without culling


def test_evaluation_runs_numpys_blas_on_one_thread_and_restores_it(monkeypatch):
    """The protocols alternate numpy and torch per camera; numpy's BLAS threads must not compete meanwhile."""
    from ncsdf.eval import protocols

    def blas_threads() -> list[int]:
        return [info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"]

    before = blas_threads()
    assert before  # numpy's BLAS is loaded and visible to threadpoolctl
    seen = []

    def recording_visible_mask(*args, **kwargs):
        seen.append(blas_threads())
        return visible_mask(*args, **kwargs)

    monkeypatch.setattr(protocols, "visible_mask", recording_visible_mask)
    cams = EvalCameras(K=K, c2w=np.eye(4)[None], width=64, height=48)
    evaluate_meshes(wall(1.0), wall(1.0), EvalSettings("visibility", 0.05, num_surface_points=2000), cams)
    assert seen and all(threads == [1] * len(before) for threads in seen)
    assert blas_threads() == before
