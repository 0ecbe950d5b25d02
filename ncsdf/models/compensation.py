"""Normal compensation f_n(x, v, n_sdf, F_g) -> (gamma, beta, theta) and the ZYX rotation (paper 3.2)."""

from __future__ import annotations

import torch
from torch import nn

from ncsdf.models.color import make_mlp
from ncsdf.models.encoding import FrequencyEncoding


def rotation_x(a: torch.Tensor) -> torch.Tensor:
    c, s, o, z = torch.cos(a), torch.sin(a), torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([o, z, z, z, c, -s, z, s, c], dim=-1).reshape(*a.shape, 3, 3)


def rotation_y(a: torch.Tensor) -> torch.Tensor:
    c, s, o, z = torch.cos(a), torch.sin(a), torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([c, z, s, z, o, z, -s, z, c], dim=-1).reshape(*a.shape, 3, 3)


def rotation_z(a: torch.Tensor) -> torch.Tensor:
    c, s, o, z = torch.cos(a), torch.sin(a), torch.ones_like(a), torch.zeros_like(a)
    return torch.stack([c, -s, z, s, c, z, z, z, o], dim=-1).reshape(*a.shape, 3, 3)


def rotate_zyx(normals: torch.Tensor, angles: torch.Tensor) -> torch.Tensor:
    """n_comp = Rz(theta) Ry(beta) Rx(gamma) n (paper eq. 9); angles (..., 3) = (gamma, beta, theta).

    Applied as three elementwise plane rotations (x first) rather than batched 3x3 matrix products,
    which showed up in the stage-2 CPU profile; the result is the same (tested against both).
    """
    cos, sin = torch.cos(angles), torch.sin(angles)
    x, y, z = normals.unbind(-1)
    y, z = cos[..., 0] * y - sin[..., 0] * z, sin[..., 0] * y + cos[..., 0] * z  # Rx(gamma)
    x, z = cos[..., 1] * x + sin[..., 1] * z, -sin[..., 1] * x + cos[..., 1] * z  # Ry(beta)
    x, y = cos[..., 2] * x - sin[..., 2] * y, sin[..., 2] * x + cos[..., 2] * y  # Rz(theta)
    return torch.stack([x, y, z], dim=-1)


class NormalCompensation(nn.Module):
    """MLP (4 hidden layers) on [enc(x), enc(v), n_sdf, F_g] -> three angles, bounded by max_angle.

    The output layer starts at zero, so the compensated normal equals the SDF normal at the stage
    switch and training is not jolted.
    """

    def __init__(
        self,
        feature_dim: int,
        hidden_dim: int = 256,
        num_layers: int = 4,
        position_frequencies: int = 6,
        view_frequencies: int = 4,
        max_angle_deg: float = 45.0,
    ) -> None:
        super().__init__()
        self.position_encoding = FrequencyEncoding(3, position_frequencies)
        self.view_encoding = FrequencyEncoding(3, view_frequencies)
        in_dim = self.position_encoding.out_dim + self.view_encoding.out_dim + 3 + feature_dim
        self.mlp = make_mlp(in_dim, hidden_dim, num_layers, 3)
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)
        self.max_angle = float(torch.deg2rad(torch.tensor(max_angle_deg)))

    def angles(self, x: torch.Tensor, view_dirs: torch.Tensor, normals: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        h = torch.cat([self.position_encoding(x), self.view_encoding(view_dirs), normals, features], dim=-1)
        return self.max_angle * torch.tanh(self.mlp(h))

    def forward(self, x: torch.Tensor, view_dirs: torch.Tensor, normals: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """Compensated unit normals, same shape as `normals`."""
        return rotate_zyx(normals, self.angles(x, view_dirs, normals, features))
