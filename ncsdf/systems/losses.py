"""The losses of paper section 3.5 (eqs. 13-15), on batches of rays."""

from __future__ import annotations

import torch
import torch.nn.functional as F


COLOR_REDUCTIONS = ("mean", "ray_sum")


def color_loss(pred: torch.Tensor, target: torch.Tensor, reduction: str = "mean") -> torch.Tensor:
    """L_c: L1 between rendered and observed colours.

    `mean`: over rays and channels (MonoSDF's code). `ray_sum`: summed over the channels of each ray,
    then the mean over rays (NeuS's code; NC-SDF eq. 13's per-ray L1 norm), 3x `mean` for the same error.
    """
    error = (pred - target).abs()
    if reduction == "mean":
        return error.mean()
    if reduction == "ray_sum":
        return error.sum(-1).mean()
    raise ValueError(f"colour loss reduction must be one of {COLOR_REDUCTIONS}, got {reduction!r}")


def normal_loss_per_ray(pred: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
    """L1(N, N_prior) + (1 - N . N_prior) of each ray (R,), with N normalised; camera frame."""
    pred = F.normalize(pred, dim=-1)
    prior = F.normalize(prior, dim=-1)
    return (pred - prior).abs().sum(-1) + (1.0 - (pred * prior).sum(-1))


def normal_loss(pred: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
    """L_n: the mean over rays of `normal_loss_per_ray`."""
    return normal_loss_per_ray(pred, prior).mean()


def eikonal_loss(gradients: torch.Tensor) -> torch.Tensor:
    """L_e: mean over samples of (|grad s| - 1)^2."""
    return ((gradients.norm(dim=-1) - 1.0) ** 2).mean()


def angle_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle in degrees between unit vectors a and b (..., 3), per vector."""
    return torch.rad2deg(torch.acos((a * b).sum(-1).clamp(-1.0, 1.0)))
