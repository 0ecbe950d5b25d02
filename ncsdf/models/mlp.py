"""The MLPs: a plain MLP (colour, normal compensation, hybrid decoder) and the geometric-init SDF MLP
(NeuS / IGR initialisation, for SDF outputs).

Both are written as the plain fp32 computation. The compute policy (ncsdf/compute.py) may set their `compute`
attribute to run the hidden layers in bf16 (ncsdf/kernels/mixed_mlp.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import nn

from ncsdf.compute import EXACT, ComputePolicy
from ncsdf.kernels import mixed_mlp


def split_sdf(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A network's output (..., 1 + F) -> (sdf (..., 1), features (..., F)). `split`, not two slices: its
    backward writes one gradient tensor, where each slice's writes a full-size zero-padded one and adds them
    (the same values: adding zeros is exact)."""
    return out.split([1, out.shape[-1] - 1], dim=-1)


class MLP(nn.Sequential):
    """A plain MLP: `num_layers` hidden layers of `hidden_dim`, each followed by `activation()`. `exact_input=False`
    lets a bf16 policy run the input layer in bf16 too (the colour net)."""

    compute: ComputePolicy = EXACT

    def __init__(self, in_dim: int, hidden_dim: int, num_layers: int, out_dim: int,
                 activation: Callable[[], nn.Module] = nn.ReLU, exact_input: bool = True) -> None:
        layers: list[nn.Module] = []
        dim = in_dim
        for _ in range(num_layers):
            layers += [nn.Linear(dim, hidden_dim), activation()]
            dim = hidden_dim
        layers.append(nn.Linear(dim, out_dim))
        super().__init__(*layers)
        self.exact_input = exact_input

    @property
    def input_dtype(self) -> torch.dtype:
        """The dtype the input layer computes in: bf16 for a mixed input layer (`exact_input=False` under bf16),
        else fp32. A caller that joins several inputs can cast each part to it and join once, in that dtype."""
        return torch.bfloat16 if self.compute.mixed and not self.exact_input else torch.float32

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.compute.mixed:
            return mixed_mlp.mlp_forward(list(self), x, self.exact_input)
        return super().forward(x)


class SDFMLP(nn.Module):
    """Softplus MLP with a mid skip connection and NeuS/IGR geometric initialisation; returns (sdf, features).

    `inside_out=True` gives SDF ~ radius - |x| at initialisation: positive around the cameras at the
    centre of the room and negative outside (SDF positive in free space, docs/conventions.md).

    The output layer (one Linear of 1 + F rows) is applied as two products of the same weights, the SDF row and the
    feature rows: the SDF gradient that the eikonal and normal losses differentiate then runs through the one SDF row
    (an outer product) instead of a product with the zero-padded (N, 1 + F) gradient, and `sdf()` (up-sampling,
    mesh export) skips the feature rows; the same values as one product up to its rounding (tests/test_models.py).
    `joint_output=True` multiplies all rows at once, for an owner that differentiates the features as well (the
    hybrid's decoder reads them), where two products would only add work.
    """

    compute: ComputePolicy = EXACT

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
        joint_output: bool = False,
    ) -> None:
        super().__init__()
        self.joint_output = joint_output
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

    def forward(self, encoded: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(sdf (..., 1), features (..., F)) at the encoded points."""
        return self._outputs(encoded, with_features=True)

    def sdf(self, encoded: torch.Tensor) -> torch.Tensor:
        """The SDF (..., 1) alone; without computing the feature rows (unless `joint_output`)."""
        return self._outputs(encoded, with_features=False)[0]

    def _outputs(self, encoded: torch.Tensor, with_features: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(sdf, features); features None when not asked for and the head can skip them."""
        if self.compute.mixed:
            return mixed_mlp.sdf_outputs(self, encoded, with_features)
        return self.output_layer(self._hidden(encoded), with_features)

    def output_layer(self, hidden: torch.Tensor, with_features: bool,
                     feature_product: Callable = nn.functional.linear) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The output layer on the last hidden activations: (sdf, features), the features by `feature_product`."""
        out = self.layers[-1]
        if self.joint_output:
            return split_sdf(out(hidden))
        weight, bias = out.weight, out.bias  # (a weight-normed layer computes its weight once)
        sdf = nn.functional.linear(hidden, weight[:1], bias[:1])
        features = feature_product(hidden, weight[1:], bias[1:]) if with_features else None
        return sdf, features

    def _hidden(self, encoded: torch.Tensor) -> torch.Tensor:
        """The last hidden layer's activations, which the output layer reads."""
        h = encoded
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if i in self.skip_layers:
                h = torch.cat([h, encoded], dim=-1) / math.sqrt(2.0)
            if i == last:
                break
            h = self.activation(layer(h))
        return h
