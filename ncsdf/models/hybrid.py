"""HybridGeometry (paper 3.4): MLP branch F_smooth + grid branch F_grid, fused by a shallow decoder.

The MLP branch is an `MLPGeometry` (frequency encoding + geometric-init SDFMLP, 4 hidden layers)
whose outputs are (s_smooth, F_smooth). The decoder reads [s_smooth, F_smooth, F_grid] and returns
(delta_s, F_g); sdf = s_smooth + delta_s. The decoder's SDF row starts at zero and the grids start
near zero, so the initial SDF is exactly the MLP branch's inside-out sphere (our choice of how to
keep the geometric initialisation through the fusion decoder).
"""

from __future__ import annotations

import torch

from ncsdf.models.geometry import Geometry, MLPGeometry
from ncsdf.models.grid_encoding import MultiResGrid
from ncsdf.models.mlp import MLP, split_sdf


class HybridGeometry(Geometry):
    """Feature-fusion hybrid of an MLP SDF and multi-resolution voxel grids."""

    def __init__(
        self,
        num_layers: int = 4,
        hidden_dim: int = 256,
        smooth_dim: int = 64,
        num_frequencies: int = 6,
        radius: float = 0.8,
        inside_out: bool = True,
        weight_norm: bool = True,
        softplus_beta: float = 100.0,
        num_levels: int = 8,
        features_per_level: int = 4,
        min_resolution: int = 16,
        max_resolution: int = 128,
        log2_hashmap_size: int = 17,
        decoder_hidden_dim: int = 64,
        decoder_layers: int = 4,
        feature_dim: int = 64,
        grid_lr_factor: float = 10.0,
        bound: float = 1.0,
    ) -> None:
        super().__init__()
        self.feature_dim = feature_dim
        self.grid_lr_factor = grid_lr_factor
        self.smooth = MLPGeometry(
            num_layers=num_layers,
            hidden_dim=hidden_dim,
            feature_dim=smooth_dim,
            num_frequencies=num_frequencies,
            skip_layers=(),
            radius=radius,
            inside_out=inside_out,
            weight_norm=weight_norm,
            softplus_beta=softplus_beta,
            joint_output=True,  # the SDF gradient runs through F_smooth too (the decoder reads it): no row to skip
        )
        self.grid = MultiResGrid(num_levels, features_per_level, min_resolution, max_resolution, log2_hashmap_size, bound)
        # Softplus: smooth second derivatives for the eikonal loss.
        self.decoder = MLP(1 + smooth_dim + self.grid.out_dim, decoder_hidden_dim, decoder_layers, 1 + feature_dim,
                           activation=lambda: torch.nn.Softplus(beta=softplus_beta))
        with torch.no_grad():
            last = self.decoder[-1]
            last.weight[0].zero_()
            last.bias[0].zero_()

    def branches(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(s_smooth, F_smooth, F_grid) of the two branches."""
        s_smooth, f_smooth = self.smooth(x)
        return s_smooth, f_smooth, self.grid(x)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        s_smooth, f_smooth, f_grid = self.branches(x)
        delta, feature = split_sdf(self.decoder(torch.cat([s_smooth, f_smooth, f_grid], dim=-1)))
        return s_smooth + delta, feature

    def parameter_groups(self, lr: float) -> list[dict]:
        """Grids at `grid_lr_factor * lr`; MLP branch and decoder at lr."""
        return [
            {"params": [self.grid.table], "lr": lr * self.grid_lr_factor, "name": "grid"},
            {"params": list(self.smooth.parameters()), "lr": lr, "name": "mlp"},
            {"params": list(self.decoder.parameters()), "lr": lr, "name": "decoder"},
        ]
