"""GridGeometry: multi-resolution voxel grids + a shallow SDF decoder (MonoSDF-grid style, paper 3.4).

The decoder is the geometric-init SDFMLP of the MLP model fed with [x, F_grid]: the grid inputs
start silent, so the initial SDF is the inside-out sphere whatever the grids hold.
Gradients: "analytic" (autograd through the trilinear gather, double backward for the eikonal
loss) or "numerical" (central finite differences, Neuralangelo; step shrinks coarse to fine).
"""

from __future__ import annotations

import math

import torch

from ncsdf.models.geometry import Geometry
from ncsdf.models.grid_encoding import MultiResGrid
from ncsdf.models.mlp import SDFMLP


class FiniteDifferenceGradient:
    """Central differences of an SDF with a step annealed geometrically from `start` to `end` over the
    first `anneal_fraction` of the run."""

    def __init__(self, start: float, end: float, anneal_fraction: float) -> None:
        self.start, self.end, self.anneal_fraction = start, end, anneal_fraction
        self.eps = start

    def set_progress(self, step: int, total_steps: int) -> None:
        anneal_steps = self.anneal_fraction * total_steps
        t = 1.0 if anneal_steps <= 0 else min(max(step / anneal_steps, 0.0), 1.0)
        self.eps = math.exp(math.log(self.start) + t * (math.log(self.end) - math.log(self.start)))

    def __call__(self, forward, x: torch.Tensor, create_graph: bool):
        """(sdf, feature, gradient) with one batched forward on x and its 6 neighbours."""
        offsets = torch.cat([torch.eye(3), -torch.eye(3)]).to(x) * self.eps  # (6, 3)
        pts = torch.cat([x[None], x[None] + offsets[:, None, :]], dim=0)  # (7, N, 3)
        with torch.set_grad_enabled(create_graph and torch.is_grad_enabled()):
            sdf_all, feat_all = forward(pts.reshape(-1, 3))
        sdf_all = sdf_all.reshape(7, *x.shape[:-1], 1)
        sdf, feature = sdf_all[0], feat_all.reshape(7, *x.shape[:-1], -1)[0]
        grad = torch.cat([sdf_all[1 + i] - sdf_all[4 + i] for i in range(3)], dim=-1) / (2.0 * self.eps)
        if not create_graph:
            sdf, feature, grad = sdf.detach(), feature.detach(), grad.detach()
        return sdf, feature, grad


class GridGeometry(Geometry):
    """Multi-resolution grids (default 8 levels x 4 channels, paper 4.1) + SDFMLP decoder."""

    def __init__(
        self,
        num_levels: int = 8,
        features_per_level: int = 4,
        min_resolution: int = 16,
        max_resolution: int = 128,
        log2_hashmap_size: int = 17,
        feature_dim: int = 64,
        hidden_dim: int = 128,
        decoder_layers: int = 2,
        radius: float = 0.8,
        inside_out: bool = True,
        softplus_beta: float = 100.0,
        weight_norm: bool = False,
        gradient: str = "analytic",
        fd_anneal_fraction: float = 1.0,
        grid_lr_factor: float = 10.0,
        bound: float = 1.0,
    ) -> None:
        super().__init__()
        if gradient not in ("analytic", "numerical"):
            raise ValueError(f"gradient must be 'analytic' or 'numerical', got {gradient!r}")
        self.feature_dim = feature_dim
        self.grid_lr_factor = grid_lr_factor
        self.encoding = MultiResGrid(num_levels, features_per_level, min_resolution, max_resolution, log2_hashmap_size, bound)
        self.decoder = SDFMLP(
            in_dim=3 + self.encoding.out_dim,
            out_dim=1 + feature_dim,
            hidden_dim=hidden_dim,
            num_layers=decoder_layers,
            skip_layers=(),
            num_identity_inputs=3,
            radius=radius,
            inside_out=inside_out,
            weight_norm=weight_norm,
            softplus_beta=softplus_beta,
        )
        cells = self.encoding.cell_sizes()
        self.finite_difference = (
            FiniteDifferenceGradient(cells[0], cells[-1], fd_anneal_fraction) if gradient == "numerical" else None
        )

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.decoder(torch.cat([x, self.encoding(x)], dim=-1))

    def sdf(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder.sdf(torch.cat([x, self.encoding(x)], dim=-1))

    def sdf_and_gradient(self, x: torch.Tensor, create_graph: bool = True):
        if self.finite_difference is None:
            return super().sdf_and_gradient(x, create_graph)
        return self.finite_difference(self.forward, x, create_graph)

    def set_progress(self, step: int, total_steps: int) -> None:
        if self.finite_difference is not None:
            self.finite_difference.set_progress(step, total_steps)

    def parameter_groups(self, lr: float) -> list[dict]:
        """Grids at `grid_lr_factor * lr`, the decoder at lr."""
        return [
            {"params": [self.encoding.table], "lr": lr * self.grid_lr_factor, "name": "grid"},
            {"params": list(self.decoder.parameters()), "lr": lr, "name": "decoder"},
        ]
