"""Monocular prior simulator: each error source follows its parameter."""

from __future__ import annotations

import numpy as np
import pytest

from ncsdf.data.synthetic.camera_path import camera_path, intrinsics
from ncsdf.data.synthetic.layout import build_room
from ncsdf.data.synthetic.materials import MaterialTable
from ncsdf.data.synthetic.params import SyntheticParams, SyntheticParamsError
from ncsdf.data.synthetic.priors import (
    angular_error_deg,
    rotate,
    simulate_depth_prior,
    simulate_normal_prior,
    smooth_rotation_field,
    tilt_toward_camera,
)
from ncsdf.data.synthetic.raycast import render_view

PARAMS = SyntheticParams(width=64, height=48, n_views=12)


@pytest.fixture(scope="module")
def views():
    room = build_room(PARAMS)
    poses = camera_path(PARAMS, room.geometry, room.size)
    K = intrinsics(PARAMS.width, PARAMS.height, PARAMS.fov_deg)
    table = MaterialTable(room.geometry, room.decor)
    return [render_view(room.geometry, table, room.decor, K, poses[i], PARAMS.width, PARAMS.height, 1) for i in range(0, 12, 2)]


def _stats(views, params):
    """Mean angular error to GT and mean camera-ward tilt (GT angle to camera - prior angle), degrees."""
    errs, tilts = [], []
    for i, v in enumerate(views):
        prior = simulate_normal_prior(v.normal, v.ray_dir, params, np.random.default_rng(i))
        np.testing.assert_allclose(np.linalg.norm(prior, axis=-1), 1.0, atol=1e-5)
        errs.append(angular_error_deg(prior, v.normal).mean())
        tilts.append((angular_error_deg(v.normal, -v.ray_dir) - angular_error_deg(prior, -v.ray_dir)).mean())
    return float(np.mean(errs)), float(np.mean(tilts))


def test_default_prior_error_is_10_to_20_degrees(views):
    err, tilt = _stats(views, PARAMS)
    assert 10.0 <= err <= 20.0
    assert tilt > 4.0


def test_more_noise_gives_larger_error(views):
    errs = [_stats(views, PARAMS.with_updates(noise_sigma=s))[0] for s in (0.0, 0.08, 0.2)]
    assert errs[0] < errs[1] - 1.0 < errs[2] - 2.0


def test_more_blur_gives_larger_error(views):
    base = PARAMS.with_updates(bias_mode="none", noise_sigma=0.0)
    errs = [_stats(views, base.with_updates(normal_blur_sigma=s))[0] for s in (0.0, 0.01, 0.03)]
    assert errs[0] < 0.05  # nothing left: the prior is the GT (up to float32 rounding)
    assert errs[0] < errs[1] < errs[2]


def test_bias_none_has_no_camera_ward_tilt(views):
    """Without blur (which itself pulls edge normals toward the camera), 'none' only adds noise."""
    no_blur = PARAMS.with_updates(normal_blur_sigma=0.0)
    _, tilt_none = _stats(views, no_blur.with_updates(bias_mode="none"))
    _, tilt_view = _stats(views, no_blur)
    assert abs(tilt_none) < 0.5
    assert tilt_view > 5.0
    # Tilt grows with bias strength; the bias-free variant errs less with the same blur and noise.
    _, tilt_strong = _stats(views, no_blur.with_updates(bias_deg=40.0))
    assert tilt_strong > tilt_view + 3.0
    assert _stats(views, PARAMS.with_updates(bias_mode="none"))[0] < _stats(views, PARAMS)[0] - 2.0


def test_tilt_follows_grazing_law():
    theta = np.radians(np.array([0.0, 30.0, 60.0, 85.0]))
    n = np.stack([np.sin(theta), np.zeros(4), -np.cos(theta)], axis=-1)  # angle theta to the camera direction -z
    ray = np.tile([0.0, 0.0, 1.0], (4, 1))
    out = tilt_toward_camera(n, ray, bias_deg=20.0, exponent=2.0)
    expected = np.degrees(theta) - 20.0 * (np.degrees(theta) / 90.0) ** 2
    np.testing.assert_allclose(angular_error_deg(out, -ray), expected, atol=1e-6)
    np.testing.assert_allclose(out[:, 1], 0.0, atol=1e-12)  # tilts in the plane of normal and view ray


def test_rotation_field_is_smooth_with_requested_rms():
    field = smooth_rotation_field(48, 64, 6.0, np.random.default_rng(0))
    rms = np.degrees(np.sqrt(np.mean(np.sum(field**2, axis=-1))))
    assert rms == pytest.approx(6.0, rel=1e-6)
    step = np.degrees(np.linalg.norm(np.diff(field, axis=1), axis=-1)).max()
    assert step < rms / 5  # neighbouring pixels rotate almost the same
    v = np.random.default_rng(1).normal(size=(48, 64, 3))
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(angular_error_deg(rotate(v, field), v).max(), np.degrees(np.linalg.norm(field, axis=-1)).max(), atol=0.5)


def test_depth_prior_is_affine_in_gt_with_unknown_scale_and_shift(views):
    v = views[0]
    prior, scale, shift = simulate_depth_prior(v.depth, PARAMS.with_updates(depth_blur_sigma=0.0, depth_noise_sigma=0.0),
                                               np.random.default_rng(0))
    np.testing.assert_allclose(prior, scale * v.depth + shift, rtol=1e-5)
    assert PARAMS.depth_scale_min <= scale <= PARAMS.depth_scale_max and 0 <= shift <= PARAMS.depth_shift_max
    blurred, s2, b2 = simulate_depth_prior(v.depth, PARAMS, np.random.default_rng(0))
    a, b = np.polyfit(v.depth.ravel(), blurred.ravel(), 1)
    assert a == pytest.approx(s2, rel=0.1)
    assert np.corrcoef(v.depth.ravel(), blurred.ravel())[0, 1] > 0.95
    assert not np.allclose(blurred, s2 * v.depth + b2, atol=1e-3)  # blurred, not exact


@pytest.mark.parametrize(
    "change, word",
    [({"bias_mode": "camera"}, "bias_mode"), ({"noise_sigma": -0.1}, "noise_sigma"), ({"width": 4}, "8x8"),
     ({"n_views": 0}, "n_views"), ({"normal_blur_sigma": 0.5}, "normal_blur_sigma"), ({"depth_scale_min": 2.0}, "depth_scale")],
)
def test_bad_parameters_give_one_clear_error(change, word):
    with pytest.raises(SyntheticParamsError, match=word):
        SyntheticParams(**change)
    with pytest.raises(SyntheticParamsError, match="unknown"):
        SyntheticParams().with_updates(bias_strength=1.0)
