"""Normal compensation f_n(x, v, n_sdf, F_g) -> (gamma, beta, theta) and the ZYX rotation (paper 3.2)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ncsdf.models.mlp import MLP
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

    `inputs` selects which of the four the MLP reads (the paper: all four).

    The output layer starts at zero, so the compensated normal equals the SDF normal at the stage
    switch and training is not jolted. With `detach_inputs` (the default; our choice, the paper is
    silent) f_n reads its inputs without passing gradients back into the geometry: the SDF then
    learns from the prior only through the rotated normal, and f_n cannot reshape the geometry's
    features or normals to make the priors easier to explain.
    """

    INPUTS = ("position", "view", "normal", "feature")

    def __init__(
        self,
        feature_dim: int,
        hidden_dim: int = 256,
        num_layers: int = 4,
        position_frequencies: int = 6,
        view_frequencies: int = 4,
        max_angle_deg: float = 45.0,
        detach_inputs: bool = True,
        inputs: Sequence[str] = INPUTS,
    ) -> None:
        super().__init__()
        unknown = set(inputs) - set(self.INPUTS)
        if unknown or not inputs:
            raise ValueError(f"NormalCompensation inputs must be a non-empty subset of {self.INPUTS}, got {list(inputs)}")
        self.inputs = tuple(name for name in self.INPUTS if name in inputs)
        self.position_encoding = FrequencyEncoding(3, position_frequencies)
        self.view_encoding = FrequencyEncoding(3, view_frequencies)
        widths = {"position": self.position_encoding.out_dim, "view": self.view_encoding.out_dim, "normal": 3, "feature": feature_dim}
        self.mlp = MLP(sum(widths[name] for name in self.inputs), hidden_dim, num_layers, 3)
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)
        self.max_angle = float(torch.deg2rad(torch.tensor(max_angle_deg)))
        self.detach_inputs = detach_inputs

    def angles(self, x: torch.Tensor, view_dirs: torch.Tensor, normals: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        encoders = {
            "position": lambda: self.position_encoding(x),
            "view": lambda: self.view_encoding(view_dirs),
            "normal": lambda: normals,
            "feature": lambda: features,
        }
        h = torch.cat([encoders[name]() for name in self.inputs], dim=-1)
        return self.max_angle * torch.tanh(self.mlp(h))

    def forward(self, x: torch.Tensor, view_dirs: torch.Tensor, normals: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """Compensated unit normals, same shape as `normals`."""
        inputs = (x, view_dirs, normals, features)
        if self.detach_inputs:
            inputs = tuple(t.detach() for t in inputs)
        return rotate_zyx(normals, self.angles(*inputs))
