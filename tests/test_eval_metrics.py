"""Metrics and point sets on meshes with known answers."""

import numpy as np
import pytest
import trimesh

from ncsdf.eval.metrics import compute_metrics, pr_curve
from ncsdf.eval.points import make_points, surface_points, voxel_downsample
from ncsdf.eval.protocols import EvalSettings, evaluate_meshes


def plane(x_len: float, y_len: float, spacing: float, z: float = 0.0) -> trimesh.Trimesh:
    nx, ny = int(round(x_len / spacing)) + 1, int(round(y_len / spacing)) + 1
    x, y = np.meshgrid(np.linspace(0, x_len, nx), np.linspace(0, y_len, ny), indexing="ij")
    v = np.stack([x, y, np.full_like(x, z)], -1).reshape(-1, 3)
    i = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    return trimesh.Trimesh(v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), process=False)


@pytest.mark.parametrize("points", ["vertices", "surface"])
def test_parallel_planes_3cm(points):
    pred, gt = plane(1, 1, 0.01, z=0.03), plane(1, 1, 0.01)
    at5 = evaluate_meshes(pred, gt, EvalSettings("none", 0.05, points)).metrics
    at2 = evaluate_meshes(pred, gt, EvalSettings("none", 0.02, points)).metrics
    for k in ("prec", "recall", "fscore"):
        assert at5[k] == 1.0 and at2[k] == 0.0
    tol = 1e-9 if points == "vertices" else 1e-3  # random samples add a tiny lateral offset
    assert at5["acc"] == pytest.approx(0.03, abs=tol)
    assert at5["comp"] == pytest.approx(0.03, abs=tol)
    assert at5["chamfer"] == pytest.approx(0.03, abs=tol)
    assert at5["normal_consistency"] == pytest.approx(1.0, abs=1e-9)


def test_plane_against_half_of_it():
    L, thr = 10.0, 0.05
    gt = plane(L, 1.0, 0.02)
    pred = plane(L / 2, 1.0, 0.02)
    m = evaluate_meshes(pred, gt, EvalSettings("none", thr, "vertices")).metrics
    assert m["prec"] == 1.0
    assert m["acc"] == pytest.approx(0.0, abs=1e-9)
    gt_x = make_points(gt, "vertices").points[:, 0]
    assert m["recall"] == pytest.approx(np.mean(gt_x < L / 2 + thr), abs=1e-9)  # the exact share
    assert m["recall"] == pytest.approx(0.5, abs=0.01)
    assert m["fscore"] == pytest.approx(2 * m["recall"] / (1 + m["recall"]))


def test_voxel_downsample_anchor_and_centroids():
    pts = np.array([[0.0, 0, 0], [0.009, 0, 0], [0.011, 0, 0], [0.05, 0.0, 0.0], [0.05, 0.001, 0.0]])
    normals = np.array([[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0], [0, 0, 1.0], [0, 0, 1.0]])
    out, nrm = voxel_downsample(pts, 0.02, normals)
    # Grid anchored at min - 0.01: x in [-0.01, 0.01) -> voxel 0, [0.01, 0.03) -> 1, 0.05 -> voxel 3.
    np.testing.assert_allclose(out, [[0.0045, 0, 0], [0.011, 0, 0], [0.05, 0.0005, 0]], atol=1e-12)
    np.testing.assert_allclose(nrm[0], [0, 1 / np.sqrt(2), 1 / np.sqrt(2)], atol=1e-12)
    # Anchored at the minimum itself, 0.0 and 0.011 would share a voxel: the half-voxel shift matters.
    assert len(np.unique(np.floor(pts[:3, 0] / 0.02))) == 1


def test_surface_sampling_is_seeded_and_uniform():
    m = plane(2, 1, 0.5)
    a, b = surface_points(m, 20000, seed=3), surface_points(m, 20000, seed=3)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, surface_points(m, 20000, seed=4).points)
    assert np.mean(a.points[:, 0] < 1.0) == pytest.approx(0.5, abs=0.02)  # uniform by area
    np.testing.assert_allclose(np.abs(a.normals[:, 2]), 1.0)


def test_pr_curve_matches_metrics():
    pred, gt = plane(1, 1, 0.02, z=0.03), plane(1, 1, 0.02)
    r = evaluate_meshes(pred, gt, EvalSettings("none"))
    curve = pr_curve(r.d_pred, r.d_gt, np.array([0.02, 0.05]))
    np.testing.assert_allclose(curve["fscore"], [0.0, 1.0])


def test_empty_point_set_is_an_error():
    from ncsdf.eval.points import PointSet

    empty = PointSet(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ValueError, match="0 points"):
        compute_metrics(empty, empty)


def test_vertex_point_set_refuses_a_coarse_mesh():
    """Walls of two triangles each (the synthetic room's GT): vertices do not sample the surface."""
    from ncsdf.eval.io import MeshEvalError

    coarse = trimesh.creation.box(extents=(5.0, 4.0, 2.7))
    fine = coarse
    for _ in range(7):  # edges of ~4 cm
        fine = fine.subdivide()
    with pytest.raises(MeshEvalError, match="GT mesh: too coarse for the `vertices` point set"):
        evaluate_meshes(fine, coarse, EvalSettings("none", 0.05, "vertices"))
    m = evaluate_meshes(fine, fine, EvalSettings("none", 0.05, "vertices")).metrics
    assert m["fscore"] == 1.0 and m["acc"] == 0.0
    assert evaluate_meshes(coarse, coarse, EvalSettings("none", 0.05, "surface")).metrics["fscore"] == 1.0
