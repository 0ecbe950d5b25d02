"""The MLP builders: a plain MLP (colour, normal compensation, hybrid decoder) and the
geometric-init SDF MLP (NeuS / IGR initialisation, for SDF outputs)."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import torch
from torch import nn


def make_mlp(in_dim: int, hidden_dim: int, num_layers: int, out_dim: int,
             activation: Callable[[], nn.Module] = nn.ReLU) -> nn.Sequential:
    """A plain MLP with `num_layers` hidden layers of `hidden_dim`, each followed by `activation()`."""
    layers: list[nn.Module] = []
    dim = in_dim
    for _ in range(num_layers):
        layers += [nn.Linear(dim, hidden_dim), activation()]
        dim = hidden_dim
    layers.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*layers)


class SDFMLP(nn.Module):
    """Softplus MLP with a mid skip connection and NeuS/IGR geometric initialisation.

    `inside_out=True` gives SDF ~ radius - |x| at initialisation: positive around the cameras at the
    centre of the room and negative outside (SDF positive in free space, docs/conventions.md).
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
