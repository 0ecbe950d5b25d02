"""Geometry models f_g(x) -> (sdf, feature): the shared interface and the MLP implementation."""

from __future__ import annotations

import torch
from torch import nn

from ncsdf.models.encoding import FrequencyEncoding
from ncsdf.models.mlp import SDFMLP


class Geometry(nn.Module):
    """Interface of every geometry model: `forward(x) -> (sdf (..., 1), feature (..., feature_dim))`.

    `sdf_and_gradient` returns the SDF gradient as well; the default uses autograd (create_graph in
    training so the eikonal loss can train it). Subclasses may override it (finite differences).
    """

    feature_dim: int

    def sdf(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward(x)[0]

    def sdf_and_gradient(
        self, x: torch.Tensor, create_graph: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        with torch.enable_grad():
            x = x.detach().requires_grad_(True)
            sdf, feature = self.forward(x)
            (grad,) = torch.autograd.grad(sdf, x, torch.ones_like(sdf), create_graph=create_graph)
        if not create_graph:
            sdf, feature, grad = sdf.detach(), feature.detach(), grad.detach()
        return sdf, feature, grad

    def set_progress(self, step: int, total_steps: int) -> None:
        """Hook for step-dependent behaviour (coarse-to-fine schedules); no-op by default."""

    def parameter_groups(self, lr: float) -> list[dict]:
        """Optimizer groups; one group at the base lr unless a model needs more (grids at a higher lr)."""
        return [{"params": list(self.parameters()), "lr": lr, "name": "geometry"}]


class MLPGeometry(Geometry):
    """Positional encoding + SDF MLP (NeuS / MonoSDF): default 8 hidden layers of 256, skip at 4."""

    def __init__(
        self,
        num_layers: int = 8,
        hidden_dim: int = 256,
        feature_dim: int = 256,
        num_frequencies: int = 6,
        skip_layers: tuple[int, ...] = (4,),
        radius: float = 0.6,
        inside_out: bool = True,
        weight_norm: bool = True,
        softplus_beta: float = 100.0,
        joint_output: bool = False,
    ) -> None:
        super().__init__()
        self.feature_dim = feature_dim
        self.encoding = FrequencyEncoding(3, num_frequencies)
        self.mlp = SDFMLP(
            in_dim=self.encoding.out_dim,
            out_dim=1 + feature_dim,
            hidden_dim=hidden_dim,
            num_layers=num_layers,
            skip_layers=tuple(skip_layers),
            num_identity_inputs=3,
            radius=radius,
            inside_out=inside_out,
            weight_norm=weight_norm,
            softplus_beta=softplus_beta,
            joint_output=joint_output,
        )

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.mlp(self.encoding(x))

    def sdf(self, x: torch.Tensor) -> torch.Tensor:
        return self.mlp.sdf(self.encoding(x))
