"""NeuS volume rendering of an SDF: coarse + hierarchical samples, section alphas, compositing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
import torch.nn.functional as F

from ncsdf.render.neus import composite, compositing_weights, sample_pdf, upsample_weights


@dataclass
class SamplingConfig:
    """Sample counts along a ray (NeuS: 64 coarse + 64 importance in 4 up-sampling steps)."""

    n_samples: int = 64
    n_importance: int = 64
    up_sample_steps: int = 4
    base_inv_s: float = 64.0


def coarse_z(near: torch.Tensor, far: torch.Tensor, n: int, perturb: bool) -> torch.Tensor:
    """n ordered depths in [near, far] (R, n); stratified jitter when perturb."""
    t = torch.linspace(0.0, 1.0, n, device=near.device)
    z = near + (far - near) * t
    if perturb and n > 1:
        step = (far - near) / (n - 1)
        z = z + (torch.rand_like(z) - 0.5) * step
        z = torch.minimum(torch.maximum(z, near), far)
        z, _ = torch.sort(z, dim=-1)
    return z


@torch.no_grad()
def hierarchical_z(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    rays_o: torch.Tensor,
    rays_d: torch.Tensor,
    z: torch.Tensor,
    cfg: SamplingConfig,
) -> torch.Tensor:
    """NeuS up-sampling: add n_importance samples near the zero crossing, in up_sample_steps rounds.

    The last round's new samples are not evaluated: no later round reads their SDF (as in NeuS's
    `cat_z_vals(..., last=True)`), which saves one evaluation of n_importance / up_sample_steps points per ray.
    """
    if cfg.n_importance <= 0 or cfg.up_sample_steps <= 0:
        return z
    per_step = cfg.n_importance // cfg.up_sample_steps
    sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * z[..., None])[..., 0]
    for i in range(cfg.up_sample_steps):
        weights = upsample_weights(z, sdf, cfg.base_inv_s * 2**i)
        new_z = sample_pdf(z, weights, per_step, deterministic=True)
        z, order = torch.sort(torch.cat([z, new_z], dim=-1), dim=-1)
        if i == cfg.up_sample_steps - 1:
            break
        new_sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * new_z[..., None])[..., 0]
        sdf = torch.gather(torch.cat([sdf, new_sdf], dim=-1), -1, order)
    return z


def render_rays(
    geometry,
    color,
    density,
    rays_o: torch.Tensor,
    rays_d: torch.Tensor,
    near: torch.Tensor,
    far: torch.Tensor,
    cfg: SamplingConfig,
    perturb: bool,
    create_graph: bool,
    cos_anneal_ratio: float = 1.0,
    upsample_sdf: Callable[[torch.Tensor], torch.Tensor] | None = None,
) -> dict[str, torch.Tensor]:
    """Render R rays; `density` (ncsdf.models.density) turns SDF values into section opacities. Returns composited rgb, normal (world, unnormalized), depth (ray distance),
    opacity, the weights, and per-sample tensors (points, dirs, gradients, features) for extra heads.
    `upsample_sdf` ((N, 3) -> (N, 1)), when given, is what the up-sampling reads instead of `geometry.sdf`
    (ncsdf.render.sdf_cache); the rendered samples always go through the geometry."""
    num_rays = rays_o.shape[0]
    z = coarse_z(near, far, cfg.n_samples, perturb)
    z = hierarchical_z(geometry.sdf if upsample_sdf is None else upsample_sdf, rays_o, rays_d, z, cfg)
    dists = z[..., 1:] - z[..., :-1]
    dists = torch.cat([dists, (far - near) / max(cfg.n_samples, 1)], dim=-1)
    mid_z = z + 0.5 * dists
    points = rays_o[:, None, :] + rays_d[:, None, :] * mid_z[..., None]
    dirs = rays_d[:, None, :].expand_as(points)
    flat_pts = points.reshape(-1, 3)
    sdf, features, gradients = geometry.sdf_and_gradient(flat_pts, create_graph=create_graph)
    sdf = sdf.reshape(num_rays, -1)
    gradients = gradients.reshape(num_rays, -1, 3)
    features = features.reshape(num_rays, -1, features.shape[-1])

    true_cos = (dirs * gradients).sum(-1)
    alpha = density.alpha(sdf, true_cos, dists, cos_anneal_ratio)
    weights = compositing_weights(alpha)

    normals = F.normalize(gradients, dim=-1)
    rgb_samples = color(points, dirs, normals, features)
    return {
        "rgb": composite(weights, rgb_samples),
        "normal": composite(weights, normals),
        "depth": (weights * mid_z).sum(-1, keepdim=True),
        "opacity": weights.sum(-1, keepdim=True),
        "weights": weights,
        "points": points,
        "dirs": dirs,
        "sdf": sdf,
        "gradients": gradients,
        "features": features,
        "normals": normals,
    }
