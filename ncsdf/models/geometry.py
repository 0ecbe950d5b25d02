"""Geometry models f_g(x) -> (sdf, feature): the shared interface and the MLP implementation."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from ncsdf.models.encoding import FrequencyEncoding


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

    def update_step(self, step: int) -> None:
        """Hook for step-dependent behaviour (coarse-to-fine schedules); no-op by default."""


class SDFMLP(nn.Module):
    """Softplus MLP with a mid skip connection and NeuS/IGR geometric initialisation.

    `inside_out=True` gives SDF ~ radius - |x| at initialisation: positive around the cameras at the
    centre of the room and negative outside, as design section 3 requires.
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        hidden_dim: int,
        num_layers: int,
        skip_layers: tuple[int, ...],
        num_identity_inputs: int,
        radius: float,
        inside_out: bool,
        weight_norm: bool,
        softplus_beta: float,
    ) -> None:
        super().__init__()
        dims = [in_dim] + [hidden_dim] * num_layers + [out_dim]
        self.skip_layers = set(skip_layers)
        if self.skip_layers and hidden_dim <= in_dim:
            raise ValueError(
                f"hidden_dim={hidden_dim} must exceed the encoded input width {in_dim} to use skip_layers="
                f"{sorted(self.skip_layers)}; widen the MLP, use fewer frequencies, or set skip_layers=[]"
            )
        self.layers = nn.ModuleList()
        for i in range(len(dims) - 1):
            out = dims[i + 1] - in_dim if (i + 1) in self.skip_layers else dims[i + 1]
            layer = nn.Linear(dims[i], out)
            self._geometric_init(layer, i, len(dims) - 2, in_dim, num_identity_inputs, radius, inside_out, out_dim)
            if weight_norm:
                layer = nn.utils.parametrizations.weight_norm(layer)
            self.layers.append(layer)
        self.activation = nn.Softplus(beta=softplus_beta)

    def _geometric_init(self, layer, i, last, in_dim, n_id, radius, inside_out, out_dim) -> None:
        with torch.no_grad():
            if i == last:
                sign = -1.0 if inside_out else 1.0
                nn.init.normal_(layer.weight, mean=sign * math.sqrt(math.pi) / math.sqrt(layer.in_features), std=1e-4)
                nn.init.constant_(layer.bias, radius if inside_out else -radius)
                return
            nn.init.constant_(layer.bias, 0.0)
            nn.init.normal_(layer.weight, 0.0, math.sqrt(2) / math.sqrt(layer.out_features))
            if i == 0:
                layer.weight[:, n_id:] = 0.0  # encoded frequencies start silent
            if i in self.skip_layers and in_dim > n_id:
                layer.weight[:, -(in_dim - n_id):] = 0.0  # skip-concatenated frequencies start silent

    def forward(self, encoded: torch.Tensor) -> torch.Tensor:
        h = encoded
        for i, layer in enumerate(self.layers):
            if i in self.skip_layers:
                h = torch.cat([h, encoded], dim=-1) / np.sqrt(2.0)
            h = layer(h)
            if i < len(self.layers) - 1:
                h = self.activation(h)
        return h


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
        )

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.mlp(self.encoding(x))
        return out[..., :1], out[..., 1:]
