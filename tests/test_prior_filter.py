"""NeuRIS's adaptive normal prior (ncsdf/systems/prior_filter.py) on a textured plane seen by posed cameras."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from ncsdf.data.modules.base import PixelBank
from ncsdf.data.scene import Scene
from ncsdf.render.rays import camera_rays
from ncsdf.systems.prior_filter import NeurisPriorFilter, NormalPriorFilter

H = W = 64
FOCAL = 50.0
PLANE_Z = 2.0  # the textured plane z = 2 (world), normal (0, 0, -1) toward the cameras
K = np.array([[FOCAL, 0.0, (W - 1) / 2], [0.0, FOCAL, (H - 1) / 2], [0.0, 0.0, 1.0]])


def look_at(eye, target) -> np.ndarray:
    """OpenCV camera-to-world (x right, y down, z forward) at `eye` looking at `target`."""
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    x = np.cross([0.0, 1.0, 0.0], f)
    x /= np.linalg.norm(x)
    c2w = np.eye(4)
    c2w[:3, :3] = np.stack([x, np.cross(f, x), f], 1)
    c2w[:3, 3] = eye
    return c2w


def texture(px: np.ndarray, py: np.ndarray, grids: np.ndarray, cell: float) -> np.ndarray:
    """Bilinear lookup of periodic random grids (3, M, M) with `cell` world units per grid cell: (P, 3)."""
    m = grids.shape[1]
    gx, gy = px / cell, py / cell
    i0, j0 = np.floor(gx).astype(int), np.floor(gy).astype(int)
    fx, fy = (gx - i0)[:, None], (gy - j0)[:, None]
    i0, j0 = i0 % m, j0 % m
    i1, j1 = (i0 + 1) % m, (j0 + 1) % m
    top = grids[:, j0, i0].T * (1 - fx) + grids[:, j0, i1].T * fx
    bottom = grids[:, j1, i0].T * (1 - fx) + grids[:, j1, i1].T * fx
    return top * (1 - fy) + bottom * fy


def plane_scene(eyes, targets=None, cell: float = 0.04, amplitude: float = 1.0, supersample: int = 3, seed: int = 0):
    """Scene of the plane z = 2 rendered by ray-plane intersection (camera_rays' pixel convention) with
    3x3 supersampling; returns the scene and the exact z-depth (N, H, W) of each pixel."""
    rng = np.random.default_rng(seed)
    grids = 0.5 + amplitude * (rng.uniform(0.0, 1.0, (3, 256, 256)) - 0.5)
    targets = targets or [(0.0, 0.0, PLANE_Z)] * len(eyes)
    c2ws = np.stack([look_at(e, t) for e, t in zip(eyes, targets)])
    sub = (np.arange(supersample) + 0.5) / supersample - 0.5
    k_t = torch.from_numpy(K)
    images, normals, depths = [], [], []
    for c2w in c2ws:
        c2w_t = torch.from_numpy(c2w)
        acc = np.zeros((H * W, 3))
        for ox, oy in itertools.product(sub, sub):
            vv, uu = np.meshgrid(np.arange(H) + oy, np.arange(W) + ox, indexing="ij")
            o, d = camera_rays(torch.from_numpy(uu.reshape(-1)), torch.from_numpy(vv.reshape(-1)), k_t, c2w_t)
            o, d = o.numpy(), d.numpy()
            x = o + ((PLANE_Z - o[:, 2]) / d[:, 2])[:, None] * d
            acc += texture(x[:, 0], x[:, 1], grids, cell)
        images.append((acc / supersample**2).reshape(H, W, 3))
        vv, uu = np.meshgrid(np.arange(H, dtype=float), np.arange(W, dtype=float), indexing="ij")
        o, d = camera_rays(torch.from_numpy(uu.reshape(-1)), torch.from_numpy(vv.reshape(-1)), k_t, c2w_t)
        o, d = o.numpy(), d.numpy()
        x = o + ((PLANE_Z - o[:, 2]) / d[:, 2])[:, None] * d
        rot = c2w[:3, :3]
        depths.append(((x - o) @ rot[:, 2]).reshape(H, W))
        normals.append(np.broadcast_to(rot.T @ np.array([0.0, 0.0, -1.0]), (H, W, 3)))
    scene = Scene(
        name="plane",
        images=np.clip(np.stack(images), 0.0, 1.0).astype(np.float32),
        normals=np.ascontiguousarray(np.stack(normals), dtype=np.float32),
        K=np.repeat(K[None], len(eyes), 0),
        c2w=c2ws,
        scale_mat=np.eye(4),
    )
    return scene, np.stack(depths)


# Reference camera 1 at the origin, neighbours 0 and 2 two units to either side, all looking at the
# plane's point (0, 0, 2): 45 degrees between the reference and each neighbour.
THREE_EYES = [(-2.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2.0, 0.0, 0.0)]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """The tensors here are tiny: extra threads only contend with other work on the machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def three_views():
    scene, depth = plane_scene(THREE_EYES)
    return PixelBank(scene), depth


def pixels(bank: PixelBank, depth: np.ndarray, ref: int, cols, rows):
    """(image, u, v, z, normal_cam) of a grid of pixels of image `ref`, with exact depth and normal."""
    vv, uu = torch.meshgrid(torch.as_tensor(rows), torch.as_tensor(cols), indexing="ij")
    vv, uu = vv.reshape(-1), uu.reshape(-1)
    image = torch.full_like(uu, ref)
    z = torch.from_numpy(depth[ref]).float()[vv, uu]
    normal = bank.normal[ref * H * W + vv * W + uu]
    return image, uu.float(), vv.float(), z, normal


def rotate(n: torch.Tensor, degrees: float, axis: str) -> torch.Tensor:
    """Camera-frame normals rotated about the camera's x or y axis."""
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    r = {"x": [[1, 0, 0], [0, c, -s], [0, s, c]], "y": [[c, 0, s], [0, 1, 0], [-s, 0, c]]}[axis]
    return n @ torch.tensor(r, dtype=n.dtype).T


def active(**kwargs) -> NeurisPriorFilter:
    f = NeurisPriorFilter(**kwargs)
    f.set_progress(1, 1)
    return f


CENTRE = range(16, 48)


def test_exact_plane_keeps_and_wrong_geometry_drops_with_neuris_defaults(three_views):
    bank, depth = three_views
    image, u, v, z, n = pixels(bank, depth, 1, CENTRE, CENTRE)
    f = active()
    assert f.keep(bank, image, u, v, z, n).float().mean() >= 0.95
    # A depth 10% off moves the warped patch by ~4 px: no neighbour agrees.
    assert f.keep(bank, image, u, v, z * 1.1, n).float().mean() <= 0.05
    # NeuRIS's 13 px patch and NCC > 0.34 are lenient toward normal errors: even at this 45-degree
    # baseline some 30-degree-wrong priors pass (measured 5-30% over texture seeds), but clearly fewer.
    for axis in ("x", "y"):
        assert f.keep(bank, image, u, v, z, rotate(n, 30.0, axis)).float().mean() <= 0.5


def test_wide_patch_rejects_a_normal_rotated_by_30_degrees(three_views):
    bank, depth = three_views
    image, u, v, z, n = pixels(bank, depth, 1, CENTRE, CENTRE)
    f = active(patch_size=11)  # 11 x 11 samples 2 px apart: a 21 px patch
    assert f.keep(bank, image, u, v, z, n).float().mean() >= 0.9
    for axis in ("x", "y"):
        assert f.keep(bank, image, u, v, z, rotate(n, 30.0, axis)).float().mean() <= 0.1


def test_rays_of_several_reference_images_in_one_call():
    # Three views 0.7 apart: every image is the reference of some rays and a neighbour of others.
    scene, depth = plane_scene([(-0.7, 0.0, 0.0), (0.0, 0.0, 0.0), (0.7, 0.0, 0.0)], supersample=1)
    bank = PixelBank(scene)
    parts = [pixels(bank, depth, ref, range(16, 48, 2), range(16, 48, 2)) for ref in range(3)]
    f = active()
    separate = torch.cat([f.keep(bank, *p) for p in parts])
    image, u, v, z, n = (torch.cat(t) for t in zip(*parts))
    perm = torch.randperm(image.shape[0], generator=torch.Generator().manual_seed(0))
    mixed = f.keep(bank, image[perm], u[perm], v[perm], z[perm], n[perm])
    assert mixed.shape == image.shape and mixed.dtype == torch.bool
    assert torch.equal(mixed, separate[perm])
    for ref in range(3):
        assert separate[image == ref].float().mean() >= 0.9
    assert f.keep(bank, image, u, v, z * 1.1, n).float().mean() <= 0.05


def test_base_filter_and_filter_before_its_start_keep_everything(three_views):
    bank, depth = three_views
    image, u, v, z, n = pixels(bank, depth, 1, CENTRE, CENTRE)
    wrong_z = z * 1.3
    base = NormalPriorFilter()
    base.set_progress(10, 100)
    assert base.keep(bank, image, u, v, wrong_z, n).all()
    assert base.keep(bank, image, u, v, wrong_z, n).shape == (image.shape[0],)

    f = NeurisPriorFilter()  # start_fraction 0.375 (NeuRIS: patchmatch_start 6e4 of end_iter 160000)
    assert f.keep(bank, image, u, v, wrong_z, n).all()  # no progress set yet: step 0
    f.set_progress(375, 1000)  # NeuRIS starts strictly after patchmatch_start
    assert f.keep(bank, image, u, v, wrong_z, n).all()
    f.set_progress(376, 1000)
    assert f.keep(bank, image, u, v, wrong_z, n).float().mean() <= 0.05
    f.set_progress(0, 1000)
    assert f.keep(bank, image, u, v, wrong_z, n).all()


def test_neighbours_are_the_nearest_images_by_index():
    scene, _ = plane_scene([(x, 0.0, 0.0) for x in np.linspace(-1.0, 1.0, 8)], supersample=1)
    bank = PixelBank(scene)
    table = NeurisPriorFilter(num_neighbours=4).neighbour_table(bank)
    assert table.shape == (8, 4)
    assert sorted(table[4].tolist()) == [2, 3, 5, 6]
    assert sorted(table[0].tolist()) == [1, 2, 3, 4]
    assert sorted(table[7].tolist()) == [3, 4, 5, 6]
    assert table[4, :2].tolist() in ([3, 5], [5, 3])  # nearest first
    assert NeurisPriorFilter(num_neighbours=20).neighbour_table(bank).shape == (8, 7)


def test_patch_outside_the_neighbour_or_reference_image_is_no_evidence():
    # Two cameras looking along +z, one unit apart in x: the left part of the reference image
    # (world x < -0.26 on the plane) is outside the neighbour's view.
    eyes = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]
    scene, depth = plane_scene(eyes, targets=[(0.0, 0.0, PLANE_Z), (1.0, 0.0, PLANE_Z)])
    bank = PixelBank(scene)
    rows = range(20, 44, 2)
    unseen = pixels(bank, depth, 0, range(7, 18), rows)
    seen = pixels(bank, depth, 0, range(38, 56), rows)
    border = pixels(bank, depth, 0, range(58, 63), range(24, 40, 3))  # inside the neighbour, not image 0
    strict, lenient = active(), active(keep_without_evidence=True)
    # Seen and consistent: kept by both.
    assert strict.keep(bank, *seen).float().mean() >= 0.9
    assert lenient.keep(bank, *seen).float().mean() >= 0.9
    # Seen but wrong depth: dropped by both.
    i, u, v, z, n = seen
    assert lenient.keep(bank, i, u, v, z * 1.1, n).float().mean() <= 0.05
    # Not seen: no evidence, so the outcome is the policy's, even with a wrong depth.
    for i, u, v, z, n in (unseen, border):
        assert not strict.keep(bank, i, u, v, z, n).any()
        assert lenient.keep(bank, i, u, v, z * 1.1, n).all()


def test_plane_behind_the_neighbour_camera_is_no_evidence():
    # The neighbour stands beyond the plane (z = 3) looking further along +z: the plane is behind it.
    eyes = [(0.0, 0.0, 0.0), (0.0, 0.0, 3.0)]
    scene, depth = plane_scene(eyes, targets=[(0.0, 0.0, PLANE_Z), (0.0, 0.0, 6.0)], supersample=1)
    bank = PixelBank(scene)
    image, u, v, z, n = pixels(bank, depth, 0, CENTRE, CENTRE)
    assert not active().keep(bank, image, u, v, z, n).any()
    assert active(keep_without_evidence=True).keep(bank, image, u, v, z, n).all()


def test_grazing_prior_plane_is_no_evidence(three_views):
    # A prior normal 88 degrees from the view direction: the plane through the rendered point nearly
    # contains the ray and, for pixels near column cx - 1.75, passes behind the reference camera within
    # the patch; its warp is meaningless, so no neighbour counts, whatever the policy.
    bank, depth = three_views
    image, u, v, z, n = pixels(bank, depth, 1, range(27, 33), range(24, 40))
    grazing = rotate(n, 88.0, "y")
    assert not active().keep(bank, image, u, v, z, grazing).any()
    assert active(keep_without_evidence=True).keep(bank, image, u, v, z, grazing).all()


@pytest.mark.parametrize("amplitude", [0.0, 1e-3])
def test_low_texture_patches_keep_the_prior(amplitude):
    # NeuRIS's regularised NCC is 1 for (near-)constant patches: the images cannot refute the prior.
    scene, depth = plane_scene(THREE_EYES, amplitude=amplitude, supersample=1)
    bank = PixelBank(scene)
    image, u, v, z, n = pixels(bank, depth, 1, CENTRE, CENTRE)
    assert active().keep(bank, image, u, v, z, rotate(n, 30.0, "y")).all()


def test_grey_cache_follows_the_rgb_tensor():
    scene, depth = plane_scene(THREE_EYES, supersample=1)
    bank = PixelBank(scene)
    image, u, v, z, n = pixels(bank, depth, 1, CENTRE, CENTRE)
    f = active()
    assert f.keep(bank, image, u, v, z * 1.1, n).float().mean() <= 0.05
    bank.rgb = torch.full_like(bank.rgb, 0.5)  # a new tensor: the filter must not reuse the old grey images
    assert f.keep(bank, image, u, v, z * 1.1, n).all()
