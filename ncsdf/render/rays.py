"""Rays from pinhole cameras and their entry/exit of the [-1, 1]^3 box; camera conventions in docs/conventions.md."""

from __future__ import annotations

import torch


def pixel_directions_camera(u: torch.Tensor, v: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Unit ray directions in the camera frame for pixel coordinates (u column, v row).

    Pixel (u, v) has its centre at coordinates (u, v): d = normalize((u - cx)/fx, (v - cy)/fy, 1).
    K is (..., 3, 3) broadcastable to u.
    """
    x = (u - K[..., 0, 2]) / K[..., 0, 0]
    y = (v - K[..., 1, 2]) / K[..., 1, 1]
    d = torch.stack([x, y, torch.ones_like(x)], dim=-1)
    return d / d.norm(dim=-1, keepdim=True)


def camera_rays(u: torch.Tensor, v: torch.Tensor, K: torch.Tensor, c2w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World-frame (origin, unit direction) for pixels; K (..., 3, 3) and c2w (..., 4, 4) per pixel."""
    d_cam = pixel_directions_camera(u, v, K)
    d_world = (c2w[..., :3, :3] @ d_cam[..., None])[..., 0]
    d_world = d_world / d_world.norm(dim=-1, keepdim=True)
    return c2w[..., :3, 3].expand_as(d_world), d_world


def near_far_from_box(rays_o: torch.Tensor, rays_d: torch.Tensor, bound: float = 1.0, min_near: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Slab test against [-bound, bound]^3: (near, far), each (R, 1). Near is clamped at min_near.

    Rays that miss the box get near = far = min_near, i.e. an empty interval.
    """
    inv_d = 1.0 / torch.where(rays_d.abs() < 1e-9, torch.full_like(rays_d, 1e-9), rays_d)
    t0 = (-bound - rays_o) * inv_d
    t1 = (bound - rays_o) * inv_d
    t_near = torch.minimum(t0, t1).amax(dim=-1, keepdim=True)
    t_far = torch.maximum(t0, t1).amin(dim=-1, keepdim=True)
    near = t_near.clamp_min(min_near)
    far = torch.maximum(t_far, near)
    return near, far


def world_to_camera(vectors: torch.Tensor, rotation_c2w: torch.Tensor) -> torch.Tensor:
    """R_c2w^T v for per-ray rotations (R, 3, 3) and vectors (R, 3)."""
    return (rotation_c2w.transpose(-1, -2) @ vectors[..., None])[..., 0]
