"""Exact geometry of the synthetic room: primitives, rendered depth/normals, cameras, GT mesh."""

from __future__ import annotations

import numpy as np
import pytest

from ncsdf.data.synthetic.camera_path import camera_path, intrinsics
from ncsdf.data.synthetic.generate import room_scale_mat
from ncsdf.data.synthetic.layout import build_room
from ncsdf.data.synthetic.materials import MaterialTable
from ncsdf.data.synthetic.params import SyntheticParams
from ncsdf.data.synthetic.primitives import Box, Cylinder, RoomShell, Sphere, frame_from_axis, rot_z
from ncsdf.data.synthetic.raycast import pixel_dirs, render_view

TINY = SyntheticParams(width=32, height=24, n_views=6)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _fd_gradient(fn, p, h=1e-6):
    g = np.stack([(fn(p + h * e) - fn(p - h * e)) / (2 * h) for e in np.eye(3)], axis=-1)
    return _unit(g)


PRIMS = [
    Box(center=[0.3, -0.2, 1.0], rotation=rot_z(0.4), half=[0.4, 0.1, 0.25]),
    Cylinder(center=[-0.2, 0.5, 0.8], rotation=frame_from_axis([0.3, 1.0, 0.2]), radius=0.05, half_length=0.3),
    Sphere(center=[0.1, 0.1, 0.2], radius=0.15),
]


@pytest.mark.parametrize("prim", PRIMS, ids=lambda p: type(p).__name__)
def test_primitive_hits_are_on_surface_with_exact_normals(prim):
    rng = np.random.default_rng(0)
    lo, hi = prim.aabb()
    targets = lo + rng.uniform(0, 1, (500, 3)) * (hi - lo)
    origins = np.array([0.0, 0.0, 3.0]) + rng.normal(0, 0.2, (500, 3))
    d = _unit(targets - origins)
    t = prim.intersect(origins, d)
    hit = np.isfinite(t)
    assert hit.sum() > 100
    p = origins[hit] + t[hit, None] * d[hit]
    assert np.abs(prim.sdf(p)).max() < 1e-9
    n = prim.normal_at(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", n, d[hit]) < 0)  # front faces seen from outside
    # Away from edges the analytic normal equals the SDF gradient.
    g = _fd_gradient(prim.sdf, p)
    agree = np.einsum("ij,ij->i", n, g) > 1 - 1e-6
    assert agree.mean() > 0.9
    # Misses really miss: the ray's closest approach stays outside the solid.
    miss = ~hit
    if miss.any():
        samples = origins[miss, None] + np.linspace(0, 6, 600)[None, :, None] * d[miss, None]
        assert prim.sdf(samples.reshape(-1, 3)).min() > -1e-3


def test_room_shell_is_positive_inside_and_hit_from_inside():
    room = RoomShell(center=[0, 0, 1.35], half=[2.5, 2.0, 1.35])
    p = np.array([[0.0, 0.0, 1.0], [2.0, 1.5, 0.5]])
    np.testing.assert_allclose(room.sdf(p), [1.0, 0.5])
    d = _unit([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(room.intersect(p, d), [2.5, 0.5])
    np.testing.assert_allclose(room.normal_at(p + room.intersect(p, d)[:, None] * d), [[-1, 0, 0], [0, 0, 1]])


def test_cylinder_known_intersection():
    cyl = Cylinder(center=[0, 0, 0], radius=0.5, half_length=1.0)  # along z
    o = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 3.0]])
    d = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    np.testing.assert_allclose(cyl.intersect(o, d), [1.5, 2.0])
    np.testing.assert_allclose(cyl.normal_at(o + np.array([1.5, 2.0])[:, None] * d), [[1, 0, 0], [0, 0, 1]], atol=1e-12)


@pytest.fixture(scope="module")
def tiny_room():
    room = build_room(TINY)
    poses = camera_path(TINY, room.geometry, room.size)
    return room, poses


def test_depth_is_z_depth_and_pixel_centre_rays_hit_the_surface(tiny_room):
    """Depth is z-depth: point = origin + depth * R @ ((u-cx)/fx, (v-cy)/fy, 1) lies on the SDF's zero set."""
    room, poses = tiny_room
    K = intrinsics(TINY.width, TINY.height, TINY.fov_deg)
    table = MaterialTable(room.geometry, room.decor)
    for i in (0, 3):
        view = render_view(room.geometry, table, room.decor, K, poses[i], TINY.width, TINY.height, supersample=1)
        dirs = pixel_dirs(K, TINY.width, TINY.height)
        pts = poses[i][:3, 3] + (view.depth[..., None] * dirs) @ poses[i][:3, :3].T
        assert np.abs(room.geometry.sdf(pts.reshape(-1, 3))).max() < 1e-4
        # The same point from the unit ray and the ray distance depth / cos.
        ray_dist = view.depth * np.linalg.norm(dirs, axis=-1)
        pts2 = poses[i][:3, 3] + (ray_dist[..., None] * view.ray_dir) @ poses[i][:3, :3].T
        np.testing.assert_allclose(pts2, pts, atol=1e-5)
        # GT normals: unit, in the camera frame, facing the camera, equal to the SDF gradient away from edges.
        n = view.normal.reshape(-1, 3)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
        assert np.all(np.einsum("ij,ij->i", n, view.ray_dir.reshape(-1, 3)) < 0)
        g_world = _fd_gradient(room.geometry.sdf, pts.reshape(-1, 3), h=1e-5)
        agree = np.einsum("ij,ij->i", n, g_world @ poses[i][:3, :3]) > 0.999
        assert agree.mean() > 0.9


def test_pixel_convention_centre_ray_is_optical_axis():
    K = intrinsics(5, 3, 60.0)
    dirs = pixel_dirs(K, 5, 3)
    np.testing.assert_allclose(dirs[1, 2], [0.0, 0.0, 1.0])  # pixel (u=2, v=1) is the centre of a 5x3 image
    assert dirs[1, 4, 0] > 0 and dirs[2, 2, 1] > 0  # u grows right (+x), v grows down (+y)
    np.testing.assert_allclose(np.degrees(2 * np.arctan(2.5 * (dirs[1, 4, 0] / 2.0))), 60.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_every_camera_is_in_free_space(seed):
    params = SyntheticParams(seed=seed, n_views=48)
    room = build_room(params)
    poses = camera_path(params, room.geometry, room.size)
    assert poses.shape == (48, 4, 4)
    clearance = room.geometry.sdf(poses[:, :3, 3])
    assert clearance.min() >= params.camera_clearance
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-10)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-10)


@pytest.mark.parametrize("seed", [0, 5])
def test_gt_mesh_agrees_with_sdf_and_faces_free_space(seed):
    room = build_room(SyntheticParams(seed=seed))
    mesh = room.geometry.mesh()
    sdf = room.geometry.sdf(mesh.vertices)
    assert np.abs(sdf).max() < 1e-6  # parts touch but never overlap: no buried vertices
    # Faces toward free space: no face has solid in front and free space behind. (Contact faces
    # between touching parts, e.g. a sofa's back against the wall, have solid on both sides.)
    centres, normals = mesh.triangles_center, mesh.face_normals
    front = room.geometry.sdf(centres + 2e-3 * normals)
    back = room.geometry.sdf(centres - 2e-3 * normals)
    assert not np.any((front < 0) & (back > 0))
    assert (front > 0).mean() > 0.5
    for prim in room.geometry.prims:  # each part's own faces point out of its solid
        m = prim.mesh()
        assert np.all(prim.sdf(m.triangles_center + 1e-3 * m.face_normals) > 0), prim.name
    np.testing.assert_allclose(mesh.bounds[1] - mesh.bounds[0], room.size, atol=1e-9)


def test_layout_has_required_objects_and_thin_parts(tiny_room):
    room, _ = tiny_room
    names = [p.name for p in room.geometry.prims]
    for required in ("door_leaf", "handle_lever", "table_top", "chair0_seat", "shelf_board0", "book0", "sofa_base", "lamp_pole"):
        assert required in names
    legs = [p for p in room.geometry.prims if p.name.startswith("table_leg")]
    assert len(legs) == 4
    for leg in legs:
        thickness = 2 * leg.radius if isinstance(leg, Cylinder) else 2 * min(leg.half[:2])
        assert thickness <= 0.04
    pole = next(p for p in room.geometry.prims if p.name == "lamp_pole")
    assert 2 * pole.radius <= 0.03
    assert np.all((room.size > [4.7, 3.7, 2.5]) & (room.size < [5.3, 4.3, 2.9]))


def test_scale_mat_fits_room_in_unit_cube_with_margin(tiny_room):
    room, _ = tiny_room
    S = room_scale_mat(room.size)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (0, 1)]) * [room.size[0] / 2, room.size[1] / 2, room.size[2]]
    normed = (corners - S[:3, 3]) / S[0, 0]
    assert np.abs(normed).max() == pytest.approx(1 / 1.05)
    np.testing.assert_allclose(normed.mean(axis=0), 0.0, atol=1e-12)
    assert np.allclose(S[:3, :3], S[0, 0] * np.eye(3))


def test_layout_depends_on_seed():
    a, b = build_room(SyntheticParams(seed=0)), build_room(SyntheticParams(seed=1))
    assert not np.allclose(a.size, b.size)
    a2 = build_room(SyntheticParams(seed=0, width=64, n_views=10))  # layout does not depend on rendering params
    np.testing.assert_array_equal(a.geometry.mesh().vertices, a2.geometry.mesh().vertices)
