"""NeuS alpha (paper section 3.1), compositing, and hierarchical up-sampling on the SDF."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def neus_alpha(sdf_prev: torch.Tensor, sdf_next: torch.Tensor, inv_s: torch.Tensor | float) -> torch.Tensor:
    """alpha = max((Phi(s_i) - Phi(s_{i+1})) / Phi(s_i), 0) with Phi = sigmoid(inv_s * x), in [0, 1].

    Computed as 1 - exp(log Phi(s_{i+1}) - log Phi(s_i)): exact, and stable deep inside surfaces
    where both CDFs underflow (NeuS's +1e-5 guards bias alpha there instead).
    """
    log_ratio = F.logsigmoid(sdf_next * inv_s) - F.logsigmoid(sdf_prev * inv_s)
    return (1.0 - torch.exp(log_ratio.clamp_max(0.0))).clamp(0.0, 1.0)


def compositing_weights(alpha: torch.Tensor) -> torch.Tensor:
    """w_i = T_i * alpha_i with T_i = prod_{j<i} (1 - alpha_j); alpha (R, S) -> weights (R, S)."""
    transmittance = torch.cumprod(
        torch.cat([torch.ones_like(alpha[..., :1]), 1.0 - alpha + 1e-7], dim=-1), dim=-1
    )[..., :-1]
    return alpha * transmittance


def composite(weights: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """sum_i w_i v_i: weights (R, S), values (R, S, C) -> (R, C)."""
    return (weights[..., None] * values).sum(dim=-2)


def section_sdf_bounds(
    sdf_mid: torch.Tensor, cos: torch.Tensor, dists: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """SDF at the two ends of each section from its midpoint value and slope (NeuS estimate)."""
    return sdf_mid - cos * dists * 0.5, sdf_mid + cos * dists * 0.5


def sample_pdf(bins: torch.Tensor, weights: torch.Tensor, n_samples: int, deterministic: bool) -> torch.Tensor:
    """Inverse-CDF sampling of the piecewise-constant pdf `weights` (R, S-1) over `bins` (R, S)."""
    weights = weights + 1e-5
    pdf = weights / weights.sum(dim=-1, keepdim=True)
    cdf = torch.cat([torch.zeros_like(pdf[..., :1]), torch.cumsum(pdf, dim=-1)], dim=-1)
    if deterministic:
        u = torch.linspace(0.5 / n_samples, 1.0 - 0.5 / n_samples, n_samples, device=bins.device)
        u = u.expand(*cdf.shape[:-1], n_samples).contiguous()
    else:
        u = torch.rand(*cdf.shape[:-1], n_samples, device=bins.device)
    idx = torch.searchsorted(cdf, u, right=True)
    below = (idx - 1).clamp_min(0)
    above = idx.clamp_max(cdf.shape[-1] - 1)
    cdf_lo, cdf_hi = torch.gather(cdf, -1, below), torch.gather(cdf, -1, above)
    bin_lo, bin_hi = torch.gather(bins, -1, below), torch.gather(bins, -1, above)
    denom = torch.where(cdf_hi - cdf_lo < 1e-5, torch.ones_like(cdf_hi), cdf_hi - cdf_lo)
    return bin_lo + (u - cdf_lo) / denom * (bin_hi - bin_lo)


def upsample_weights(z_vals: torch.Tensor, sdf: torch.Tensor, inv_s: float) -> torch.Tensor:
    """NeuS up-sampling weights per section from SDF values at the sample points (no gradient)."""
    prev_sdf, next_sdf = sdf[..., :-1], sdf[..., 1:]
    dists = z_vals[..., 1:] - z_vals[..., :-1]
    mid_sdf = 0.5 * (prev_sdf + next_sdf)
    cos = (next_sdf - prev_sdf) / (dists + 1e-5)
    prev_cos = torch.cat([torch.zeros_like(cos[..., :1]), cos[..., :-1]], dim=-1)
    cos = torch.minimum(cos, prev_cos).clamp(-1e3, 0.0)
    lo, hi = section_sdf_bounds(mid_sdf, cos, dists)
    return compositing_weights(neus_alpha(lo, hi, inv_s))
