"""Monocular prior simulator: normal priors that err like real networks, and an affine depth prior.

Normal prior = noise(rotation_field(bias(blur(GT)))), each stage a parameter:
(a) blur: Gaussian over-smoothing at image scale (sigma a fraction of the width), so thin
    structures and edges blur away;
(b) view-dependent bias (bias_mode='view'): each normal is tilted toward the camera by
    bias_deg * (angle/90deg)^bias_exponent, where angle is between the normal and the direction to
    the camera (grazing surfaces tilt most), then rotated by a smooth per-image rotation field;
(c) per-pixel Gaussian noise on the vector, renormalised.
bias_mode='none' keeps (a) and (c) only, to separate the effect of view-dependent bias.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter

from ncsdf.data.synthetic.params import SyntheticParams


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def angular_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel angle in degrees between unit vector fields a and b (..., 3)."""
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def blur_field(x: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian blur of an (H, W[, C]) field over the image axes."""
    if sigma_px <= 0:
        return x.copy()
    sig = (sigma_px, sigma_px) + (0,) * (x.ndim - 2)
    return gaussian_filter(x, sigma=sig, mode="nearest")


def tilt_toward_camera(normal: np.ndarray, ray_dir: np.ndarray, bias_deg: float, exponent: float) -> np.ndarray:
    """Rotate each normal toward the camera (-ray_dir) by bias_deg * (angle / 90 deg)^exponent."""
    to_cam = -ray_dir
    cos = np.clip(np.sum(normal * to_cam, axis=-1), -1.0, 1.0)
    theta = np.arccos(cos)
    tilt = np.radians(bias_deg) * np.clip(theta / (np.pi / 2), 0.0, None) ** exponent
    tilt = np.minimum(tilt, theta)
    sin_t = np.sin(theta)
    safe = sin_t > 1e-6
    w_n = np.where(safe, np.sin(theta - tilt) / np.where(safe, sin_t, 1.0), 1.0)
    w_c = np.where(safe, np.sin(tilt) / np.where(safe, sin_t, 1.0), 0.0)
    return _normalize(w_n[..., None] * normal + w_c[..., None] * to_cam)


def smooth_rotation_field(height: int, width: int, rms_deg: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) axis-angle vectors varying smoothly over the image with RMS angle ~ rms_deg."""
    v, u = np.meshgrid(np.linspace(-1, 1, height), np.linspace(-1, 1, width), indexing="ij")
    field = np.zeros((height, width, 3))
    n_waves = 4
    for c in range(3):
        field[..., c] += rng.normal()  # a per-image constant rotation
        for _ in range(n_waves):
            f = rng.uniform(0.3, 1.2, 2) * np.pi
            field[..., c] += rng.normal() * np.cos(f[0] * u + f[1] * v + rng.uniform(0, 2 * np.pi))
    rms = np.sqrt(np.mean(np.sum(field**2, axis=-1)))
    return field * (np.radians(rms_deg) / max(rms, 1e-12))


def rotate(vecs: np.ndarray, axis_angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of vectors (..., 3) by per-element axis-angle vectors (..., 3)."""
    angle = np.linalg.norm(axis_angle, axis=-1, keepdims=True)
    k = axis_angle / np.maximum(angle, 1e-12)
    cos, sin = np.cos(angle), np.sin(angle)
    kv = np.sum(k * vecs, axis=-1, keepdims=True)
    return vecs * cos + np.cross(k, vecs) * sin + k * kv * (1.0 - cos)


def simulate_normal_prior(gt_normal: np.ndarray, ray_dir: np.ndarray, params: SyntheticParams,
                          rng: np.random.Generator) -> np.ndarray:
    """A monocular-style normal prior (H, W, 3), unit vectors in the camera frame."""
    h, w, _ = gt_normal.shape
    n = _normalize(blur_field(gt_normal.astype(np.float64), params.normal_blur_sigma * w))
    if params.bias_mode == "view":
        n = tilt_toward_camera(n, ray_dir.astype(np.float64), params.bias_deg, params.bias_exponent)
        if params.rotation_field_deg > 0:
            n = rotate(n, smooth_rotation_field(h, w, params.rotation_field_deg, rng))
    if params.noise_sigma > 0:
        n = n + rng.normal(0.0, params.noise_sigma, n.shape)
    return _normalize(n).astype(np.float32)


def simulate_depth_prior(gt_depth: np.ndarray, params: SyntheticParams, rng: np.random.Generator) -> tuple[np.ndarray, float, float]:
    """A monocular-style depth prior a * blur(z) * (1 + noise) + b with unknown per-image a, b."""
    w = gt_depth.shape[1]
    scale = float(np.exp(rng.uniform(np.log(params.depth_scale_min), np.log(params.depth_scale_max))))
    shift = float(rng.uniform(0.0, params.depth_shift_max))
    z = blur_field(gt_depth.astype(np.float64), params.depth_blur_sigma * w)
    z = z * (1.0 + rng.normal(0.0, params.depth_noise_sigma, z.shape))
    return (scale * z + shift).astype(np.float32), scale, shift
