"""Depth rendering against analytic depth."""

import numpy as np
import trimesh

from ncsdf.eval.rasterize import rasterize_depth

K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
W, H = 64, 48


def quad(corners, flip=False) -> trimesh.Trimesh:
    f = np.array([[0, 2, 1], [0, 3, 2]])
    return trimesh.Trimesh(np.asarray(corners, float), f[:, ::-1] if flip else f, process=False)


def ray_z(plane_n, plane_d):
    """Analytic camera z of the plane n.x = d along each pixel-centre ray (camera at the origin)."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    r = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    return plane_d / (r @ plane_n)


def test_fronto_parallel_plane_and_backface_culling():
    m = quad([[-9, -9, 2], [9, -9, 2], [9, 9, 2], [-9, 9, 2]])  # normal -z: faces the camera
    np.testing.assert_allclose(rasterize_depth(m, K, np.eye(4), W, H), 2.0, rtol=1e-6)
    back = quad([[-9, -9, 2], [9, -9, 2], [9, 9, 2], [-9, 9, 2]], flip=True)
    assert rasterize_depth(back, K, np.eye(4), W, H).max() == 0.0
    np.testing.assert_allclose(rasterize_depth(back, K, np.eye(4), W, H, cull_backfaces=False), 2.0, rtol=1e-6)


def test_tilted_plane_crossing_the_near_plane():
    # Plane z = 0.4 + 0.5 x: it passes behind the camera for x < -0.8, so triangles are clipped.
    xs = np.array([-20.0, 20.0])
    c = [[xs[0], -20, 0.4 + 0.5 * xs[0]], [xs[1], -20, 0.4 + 0.5 * xs[1]],
         [xs[1], 20, 0.4 + 0.5 * xs[1]], [xs[0], 20, 0.4 + 0.5 * xs[0]]]
    near = 0.45  # inside the view the plane's depth spans about 0.30..0.58 m
    d = rasterize_depth(quad(c), K, np.eye(4), W, H, near=near, cull_backfaces=False)
    z = ray_z(np.array([-0.5, 0, 1.0]), 0.4)
    expect = np.where(z >= near, z, 0.0)
    clear = np.abs(z - near) > 1e-3
    np.testing.assert_allclose(d[clear], expect[clear], rtol=1e-4, atol=1e-6)
    assert (d == 0).any() and (d > 0).any()  # the near plane really cut the image


def test_nearest_surface_wins_and_pose_is_applied():
    far = quad([[-9, -9, 3], [9, -9, 3], [9, 9, 3], [-9, 9, 3]])
    near = quad([[-0.2, -0.2, 1], [0.2, -0.2, 1], [0.2, 0.2, 1], [-0.2, 0.2, 1]])
    both = trimesh.util.concatenate([far, near])
    c2w = np.eye(4)
    c2w[:3, 3] = [0, 0, -1.0]  # camera moved back 1 m: depths grow by 1
    d = rasterize_depth(both, K, c2w, W, H)
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    x, y = (u - K[0, 2]) / K[0, 0] * 2, (v - K[1, 2]) / K[1, 1] * 2  # ray hits z=1 plane at depth 2
    inside = (np.abs(x) < 0.199) & (np.abs(y) < 0.199)
    np.testing.assert_allclose(d[inside], 2.0, rtol=1e-6)
    np.testing.assert_allclose(d[(np.abs(x) > 0.201) | (np.abs(y) > 0.201)], 4.0, rtol=1e-6)
