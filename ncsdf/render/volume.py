"""NeuS volume rendering of an SDF: coarse + hierarchical samples, section alphas, compositing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
import torch.nn.functional as F

from ncsdf.render.neus import composite, compositing_weights, sample_pdf, upsample_weights


@dataclass
class SamplingConfig:
    """Sample counts along a ray (NeuS: 64 coarse + 64 importance in 4 up-sampling steps). `up_sample_probes` > 0:
    the up-sampling reads the SDF at that many stratified depths per ray instead of at the rendered coarse samples
    (cheap where it reads ncsdf.render.sdf_cache); 0: at the coarse samples, as NeuS."""

    n_samples: int = 64
    n_importance: int = 64
    up_sample_steps: int = 4
    up_sample_probes: int = 0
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


def probe_depths(near: torch.Tensor, far: torch.Tensor, cfg: SamplingConfig, perturb: bool) -> torch.Tensor | None:
    """The depths the up-sampling reads (R, up_sample_probes), stratified as `coarse_z`; None where
    `up_sample_probes` is 0 (the up-sampling reads the coarse samples)."""
    return coarse_z(near, far, cfg.up_sample_probes, perturb) if cfg.up_sample_probes > 0 else None


@torch.no_grad()
def hierarchical_z(
    sdf_fn: Callable[[torch.Tensor], torch.Tensor],
    rays_o: torch.Tensor,
    rays_d: torch.Tensor,
    z: torch.Tensor,
    cfg: SamplingConfig,
    probe_z: torch.Tensor | None = None,
) -> torch.Tensor:
    """NeuS up-sampling: add n_importance samples near the zero crossing, in up_sample_steps rounds.

    The rounds read the SDF at `z` and their own new samples, as NeuS does; with `probe_z` (R, P) they read it
    at those depths instead, and the result is `z` with only the new samples added (a cheap SDF, such as
    ncsdf.render.sdf_cache, can be probed densely without rendering the probes).
    The last round's new samples are not evaluated: no later round reads their SDF (as in NeuS's
    `cat_z_vals(..., last=True)`), which saves one evaluation of n_importance / up_sample_steps points per ray.
    """
    if cfg.n_importance <= 0 or cfg.up_sample_steps <= 0:
        return z
    per_step = cfg.n_importance // cfg.up_sample_steps
    probe = z if probe_z is None else probe_z
    added = []
    sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * probe[..., None])[..., 0]
    for i in range(cfg.up_sample_steps):
        weights = upsample_weights(probe, sdf, cfg.base_inv_s * 2**i)
        new_z = sample_pdf(probe, weights, per_step, deterministic=True)
        added.append(new_z)
        probe, order = torch.sort(torch.cat([probe, new_z], dim=-1), dim=-1)
        if i == cfg.up_sample_steps - 1:
            break
        new_sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * new_z[..., None])[..., 0]
        sdf = torch.gather(torch.cat([sdf, new_sdf], dim=-1), -1, order)
    if probe_z is None:
        return probe
    return torch.sort(torch.cat([z, *added], dim=-1), dim=-1).values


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
    z = hierarchical_z(geometry.sdf if upsample_sdf is None else upsample_sdf, rays_o, rays_d, z, cfg,
                       probe_depths(near, far, cfg, perturb))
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
