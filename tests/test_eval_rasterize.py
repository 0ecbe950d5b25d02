"""Depth rendering against analytic depth."""

import numpy as np
import pytest
import torch
import trimesh

from ncsdf.eval.rasterize import DepthRasterizer, _clip_near, rasterize_depth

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


def plain_depth(r: DepthRasterizer, K, c2w, width, height, near, cull_backfaces) -> np.ndarray:
    """The rasteriser before per-vertex projection and image culling: every face gathered, clipped and given
    edge functions, the off-image ones dropped only at the end."""
    c2w_t = torch.as_tensor(c2w, dtype=torch.float64)
    R, t = c2w_t[:3, :3], c2w_t[:3, 3]
    tri = ((r.vertices - t) @ R)[r.faces]
    if cull_backfaces:
        n = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        tri = tri[(n * tri[:, 0]).sum(1) < 0]
    tri = _clip_near(tri[(tri[..., 2] >= near).any(1)], near)
    z = tri[..., 2]
    x = K[0, 0] * tri[..., 0] / z + K[0, 2]
    y = K[1, 1] * tri[..., 1] / z + K[1, 2]
    u0, u1 = torch.ceil(x.min(1).values).clamp(min=0), torch.floor(x.max(1).values).clamp(max=width - 1)
    v0, v1 = torch.ceil(y.min(1).values).clamp(min=0), torch.floor(y.max(1).values).clamp(max=height - 1)
    xl, yl = x - u0[:, None], y - v0[:, None]
    j, k = [1, 2, 0], [2, 0, 1]
    ea, eb = -(yl[:, k] - yl[:, j]), xl[:, k] - xl[:, j]
    ec = (yl[:, k] - yl[:, j]) * xl[:, j] - (xl[:, k] - xl[:, j]) * yl[:, j]
    area = ec.sum(1)
    sel = ((u1 >= u0) & (v1 >= v0) & (area.abs() > 1e-12)).nonzero().squeeze(1)
    inv_area = 1.0 / area[sel, None]
    ea, eb, ec = (e[sel] * inv_area for e in (ea, eb, ec))
    iz = 1.0 / z[sel]
    coef = torch.cat([ea, eb, ec, (ea * iz).sum(1, keepdim=True), (eb * iz).sum(1, keepdim=True),
                      (ec * iz).sum(1, keepdim=True)], 1).to(torch.float32)
    u0, v0 = u0[sel].long(), v0[sel].long()
    bw = u1[sel].long() - u0 + 1
    zbuf = torch.full((height * width,), float("inf"), dtype=torch.float32)
    DepthRasterizer._raster_chunk(zbuf, coef, u0, v0, bw, bw * (v1[sel].long() - v0 + 1), width)
    zbuf[torch.isinf(zbuf)] = 0.0
    return zbuf.view(height, width).numpy()


@pytest.mark.parametrize("cull_backfaces", [True, False])
def test_culled_rasteriser_gives_the_plain_rasterisers_depth(cull_backfaces):
    """Per-vertex projection and image culling change which faces are worked on, not any pixel's depth:
    random triangles around and behind the camera (many crossing the near plane, most off the image)."""
    rng = np.random.default_rng(3)
    centres = rng.uniform(-3, 3, size=(600, 1, 3))
    mesh = trimesh.Trimesh((centres + rng.normal(scale=0.4, size=(600, 3, 3))).reshape(-1, 3),
                           np.arange(1800).reshape(600, 3), process=False)
    r = DepthRasterizer(mesh)
    for _ in range(4):
        c2w = np.eye(4)
        c2w[:3, :3] = trimesh.transformations.random_rotation_matrix(rng.uniform(size=3))[:3, :3]
        c2w[:3, 3] = rng.uniform(-0.5, 0.5, size=3)
        expected = plain_depth(r, K, c2w, W, H, 0.2, cull_backfaces)
        got = r.depth(K, c2w, W, H, near=0.2, cull_backfaces=cull_backfaces)
        assert (expected > 0).mean() > 0.3  # the view really sees surface
        np.testing.assert_array_equal(got, expected)
