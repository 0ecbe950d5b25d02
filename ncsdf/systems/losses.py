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


def normal_angle_per_ray(pred: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
    """The angle in radians between N and N_prior of each ray (R,): NeuRIS's normal loss (its
    `get_angular_error`); the cosine is clamped inside (-1, 1) so the gradient stays finite."""
    cos = (F.normalize(pred, dim=-1) * F.normalize(prior, dim=-1)).sum(-1)
    return torch.acos(cos.clamp(-1.0 + 1e-6, 1.0 - 1e-6))


NORMAL_ERRORS = {"l1_cos": normal_loss_per_ray, "angle": normal_angle_per_ray}


def normal_loss(pred: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
    """L_n: the mean over rays of `normal_loss_per_ray`."""
    return normal_loss_per_ray(pred, prior).mean()


def eikonal_loss(gradients: torch.Tensor) -> torch.Tensor:
    """L_e: mean over samples of (|grad s| - 1)^2."""
    return ((gradients.norm(dim=-1) - 1.0) ** 2).mean()


def angle_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle in degrees between unit vectors a and b (..., 3), per vector."""
    return torch.rad2deg(torch.acos((a * b).sum(-1).clamp(-1.0, 1.0)))


def solve_scale_shift(pred: torch.Tensor, target: torch.Tensor, group: torch.Tensor, num_groups: int,
                      weight: torch.Tensor, min_rays: int = 8) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Per group g, the least-squares (scale_g, shift_g) minimising sum_r w_r (scale_g pred_r + shift_g - target_r)^2
    over the rays r of that group, in closed form (MiDaS / MonoSDF `compute_scale_and_shift`).

    pred, target, weight: (R,); group: (R,) long in [0, num_groups). Returns scale, shift and `solved`
    (num_groups,): a group is solved when it has at least `min_rays` weighted rays and its predictions
    are not all equal (otherwise scale and shift are 0). Gradients flow through the solve, as in MonoSDF.
    """
    def total(x: torch.Tensor) -> torch.Tensor:
        return torch.zeros(num_groups, dtype=x.dtype, device=x.device).index_add(0, group, x)

    a00, a01, a11 = total(weight * pred * pred), total(weight * pred), total(weight)
    b0, b1 = total(weight * pred * target), total(weight * target)
    det = a00 * a11 - a01 * a01
    solved = (a11 >= min_rays) & (det > 1e-10 * a11.clamp_min(1.0) ** 2)
    safe_det = torch.where(solved, det, torch.ones_like(det))
    scale = torch.where(solved, (a11 * b0 - a01 * b1) / safe_det, torch.zeros_like(det))
    shift = torch.where(solved, (-a01 * b0 + a00 * b1) / safe_det, torch.zeros_like(det))
    return scale, shift, solved


def depth_loss(pred: torch.Tensor, prior: torch.Tensor, image: torch.Tensor, mask: torch.Tensor,
               min_rays: int = 8) -> torch.Tensor:
    """MonoSDF's scale-and-shift-invariant depth loss (its data term): per image of the batch, the rendered
    z-depth is aligned to the monocular prior by `solve_scale_shift`, then sum (aligned - prior)^2 / (2 M)
    over the M masked rays of solved images (MonoSDF's `mse_loss`, batch-based reduction).

    pred, prior, mask: (R,); image: (R,) the image of each ray. 0 (with gradient) when nothing is solved.
    """
    images, group = torch.unique(image, return_inverse=True)
    weight = mask.to(pred.dtype)
    scale, shift, solved = solve_scale_shift(pred, prior, group, images.numel(), weight, min_rays)
    used = weight * solved[group].to(pred.dtype)
    residual = scale[group] * pred + shift[group] - prior
    return (used * residual * residual).sum() / (2.0 * used.sum()).clamp_min(1.0)


def smoothness_loss(gradients: torch.Tensor, neighbour_gradients: torch.Tensor) -> torch.Tensor:
    """MonoSDF's (UNISURF's) smoothness: mean |n(x) - n(x + dx)| between SDF normals of nearby points."""
    n1 = gradients / (gradients.norm(dim=-1, keepdim=True) + 1e-5)
    n2 = neighbour_gradients / (neighbour_gradients.norm(dim=-1, keepdim=True) + 1e-5)
    return (n1 - n2).norm(dim=-1).mean()
