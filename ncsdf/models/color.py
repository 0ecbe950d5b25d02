"""Colour model f_c(x, v, n_sdf, F_g) -> rgb (NeuS / IDR rendering network)."""

from __future__ import annotations

import torch
from torch import nn

from ncsdf.models.encoding import FrequencyEncoding
from ncsdf.models.mlp import MLP


class ColorNet(nn.Module):
    """View-dependent radiance: concat(x, enc(v), n_sdf, F_g) -> 4 hidden layers -> sigmoid rgb."""

    def __init__(self, feature_dim: int, hidden_dim: int = 256, num_layers: int = 4, view_frequencies: int = 4) -> None:
        super().__init__()
        self.view_encoding = FrequencyEncoding(3, view_frequencies)
        self.mlp = MLP(3 + self.view_encoding.out_dim + 3 + feature_dim, hidden_dim, num_layers, 3, exact_input=False)

    def forward(self, x: torch.Tensor, view_dirs: torch.Tensor, normals: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        parts = (x, self.view_encoding(view_dirs), normals, features)
        # each part in the dtype the input layer computes in, then one join: under bf16 the join is half the bytes
        # and no cast pass over it, forward or backward (the same values: autocast would round the fp32 join alike)
        h = torch.cat([part.to(self.mlp.input_dtype) for part in parts], dim=-1)
        return torch.sigmoid(self.mlp(h))
