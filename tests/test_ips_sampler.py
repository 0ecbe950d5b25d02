"""InformativePixelSampler: texture maps, r / l_i schedule, batch composition, seeds, cache, preview."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ncsdf.data.informative import InformativePixelSampler, PiecewiseLinear, cached_texture_maps, texture_maps
from ncsdf.data.scene import Scene


def half_textured_scene(n: int = 3, h: int = 40, w: int = 60, masks: bool = False) -> Scene:
    """Left half: a fine checkerboard (rich texture); right half: flat grey (texture-less)."""
    yy, xx = np.mgrid[0:h, 0:w]
    checker = (((yy // 3) + (xx // 3)) % 2).astype(np.float32)
    img = np.where(xx < w // 2, checker, 0.5)[..., None].repeat(3, -1)
    images = np.stack([img] * n).astype(np.float32)
    normals = np.zeros((n, h, w, 3), np.float32)
    normals[..., 2] = -1.0
    K = np.repeat(np.array([[50.0, 0, w / 2], [0, 50.0, h / 2], [0, 0, 1]], np.float32)[None], n, 0)
    mask = None
    if masks:
        mask = np.ones((n, h, w), bool)
        mask[:, : h // 2] = False
    return Scene("halves", images, normals, K, np.repeat(np.eye(4, dtype=np.float32)[None], n, 0), np.eye(4), masks=mask)


def make(scene: Scene, **kw) -> InformativePixelSampler:
    args = dict(seed=0, milestones=[0.0, 0.2, 0.6], ratio=[0.0, 0.0, 0.6], threshold=[0.1, 0.1, 0.5], cache_dir=None)
    args.update(kw)
    return InformativePixelSampler(scene, **args)


def test_texture_maps_are_in_unit_range_and_high_only_where_there_is_texture():
    scene = half_textured_scene()
    maps = texture_maps(scene.images, 50, 150, 2.0)
    assert maps.shape == scene.images.shape[:3] and maps.min() >= 0 and maps.max() == pytest.approx(1.0)
    w = scene.width
    assert maps[:, 5:-5, 3 : w // 2 - 8].mean() > 0.5
    assert maps[:, :, w // 2 + 8 :].max() < 1e-3


def test_schedule_values_at_given_steps():
    s = make(half_textured_scene())
    assert s.ratio(0, 100) == 0.0 and s.ratio(20, 100) == 0.0  # starts purely random
    assert s.ratio(40, 100) == pytest.approx(0.3) and s.ratio(60, 100) == pytest.approx(0.6) and s.ratio(10_000, 100) == pytest.approx(0.6)
    assert s.threshold(0, 100) == pytest.approx(0.1) and s.threshold(40, 100) == pytest.approx(0.3) and s.threshold(99, 100) == pytest.approx(0.5)
    assert s.log_values(40, 100) == {"ips_ratio": pytest.approx(0.3), "ips_threshold": pytest.approx(0.3)}
    with pytest.raises(ValueError):
        PiecewiseLinear([0, 1], [0.0])


def test_share_from_the_high_texture_set_equals_r_within_sampling_error():
    scene = half_textured_scene()
    s = make(scene)
    high = torch.from_numpy(s.texture.reshape(-1) >= s.threshold(80, 100))
    frac_high = float(high.float().mean())
    n, step = 20_000, 80
    r = s.ratio(step, 100)
    idx = s.sample(n, step, 100)
    assert idx.shape == (n,) and idx.dtype == torch.long and int(idx.min()) >= 0 and int(idx.max()) < s.num_pixels
    # The first r*N come from {texture >= l_i} only; the rest are uniform over all pixels.
    n_info = int(round(r * n))
    assert bool(high[idx[:n_info]].all())
    expected = r + (1 - r) * frac_high
    sigma = np.sqrt(expected * (1 - expected) / n)
    assert abs(float(high[idx].float().mean()) - expected) < 4 * sigma
    assert abs(float(high[idx[n_info:]].float().mean()) - frac_high) < 4 * np.sqrt(frac_high * (1 - frac_high) / (n - n_info))


def test_step_zero_is_pure_random_sampling():
    s = make(half_textured_scene())
    high = torch.from_numpy(s.texture.reshape(-1) >= 0.1)
    idx = s.sample(20_000, 0, 100)
    p = float(high.float().mean())
    assert abs(float(high[idx].float().mean()) - p) < 4 * np.sqrt(p * (1 - p) / 20_000)


def test_sampling_is_reproducible_from_the_seed():
    scene = half_textured_scene()
    a, b, c = make(scene, seed=3), make(scene, seed=3), make(scene, seed=4)
    for step in (0, 50, 90):
        xa, xb, xc = a.sample(512, step, 100), b.sample(512, step, 100), c.sample(512, step, 100)
        assert torch.equal(xa, xb) and not torch.equal(xa, xc)


def test_masks_restrict_both_parts_of_the_batch():
    scene = half_textured_scene(masks=True)
    s = make(scene)
    idx = s.sample(4000, 90, 100)
    assert bool(torch.from_numpy(scene.masks.reshape(-1))[idx].all())


def test_texture_maps_are_cached_and_reused(tmp_path):
    scene = half_textured_scene()
    first = cached_texture_maps(scene.images, 50, 150, 2.0, str(tmp_path))
    files = list(tmp_path.glob("texture_*.npy"))
    assert len(files) == 1
    np.save(files[0], np.full_like(first, 0.25))  # prove the second call reads the file
    assert np.all(cached_texture_maps(scene.images, 50, 150, 2.0, str(tmp_path)) == np.float16(0.25))
    cached_texture_maps(scene.images, 30, 150, 2.0, str(tmp_path))  # other parameters: another key
    assert len(list(tmp_path.glob("texture_*.npy"))) == 2


def test_preview_image():
    s = make(half_textured_scene())
    img = s.preview(max_images=2)
    assert img.dtype == np.uint8 and img.shape == (2 * 40, 3 * 60, 3)


def test_empty_informative_set_falls_back_to_uniform():
    s = make(half_textured_scene(), threshold=[2.0, 2.0, 2.0])
    assert s.sample(100, 90, 100).shape == (100,)


def test_texture_at_reads_the_texture_map_of_flat_pixel_indices():
    scene = half_textured_scene()
    sampler = make(scene)
    index = sampler.sample(200, 10**6, 100)
    image, pixel = index // (scene.height * scene.width), index % (scene.height * scene.width)
    expected = sampler.texture[image.numpy(), (pixel // scene.width).numpy(), (pixel % scene.width).numpy()]
    assert np.allclose(sampler.texture_at(index).numpy(), expected)
    assert sampler.texture_at(index).max() > 0.5  # the textured half is drawn


def test_a_sampler_without_texture_maps_says_so_through_the_base_hooks():
    from ncsdf.data.samplers import RandomPixelSampler

    s = RandomPixelSampler(half_textured_scene())
    index = s.sample(64, 0, 100)
    assert index.shape == (64,) and s.texture_at(index) is None and s.preview() is None
    assert s.log_values(0, 100) == {}
