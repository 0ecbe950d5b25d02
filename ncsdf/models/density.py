"""The renderer's density: how SDF values along a ray become section opacities alpha.

`NeuSDensity` is NeuS's logistic density with the learnable sharpness tau (inv_s); `LaplaceDensity` is
VolSDF's sigma = (1 / beta) * Psi_beta(-s) with a learnable beta. Both expose the same `alpha`,
`set_progress` and `log_values`, so the renderer and the systems do not know which one they hold
(`density=neus|volsdf`).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from ncsdf.render.neus import neus_alpha, section_sdf_bounds


class NeuSDensity(nn.Module):
    """inv_s = exp(10 * log_s), clamped from below so a falling tau cannot blur the surface away.

    The floor can rise linearly from `min_inv_s` to `final_min_inv_s` over the first `floor_fraction`
    of the run (coarse to fine): on short schedules the learned tau rises too slowly and leaves the
    surface blurred. `final_min_inv_s: null` keeps the floor at `min_inv_s` (NeuS).
    """

    def __init__(
        self,
        init_inv_s: float = 20.0,
        min_inv_s: float = 1.0,
        max_inv_s: float = 1e4,
        final_min_inv_s: float | None = None,
        floor_fraction: float = 1.0,
    ) -> None:
        super().__init__()
        self.log_s = nn.Parameter(torch.tensor(math.log(init_inv_s) / 10.0))
        self.min_inv_s = min_inv_s
        self.max_inv_s = max_inv_s
        self.final_min_inv_s = final_min_inv_s
        self.floor_fraction = floor_fraction
        self.floor = min_inv_s

    def set_progress(self, step: int, total_steps: int) -> None:
        """Move the floor along its schedule (called every training step)."""
        floor_steps = self.floor_fraction * total_steps
        if self.final_min_inv_s is None or floor_steps <= 0:
            return
        t = min(max(step, 0) / floor_steps, 1.0)
        self.floor = self.min_inv_s + t * (self.final_min_inv_s - self.min_inv_s)

    def forward(self) -> torch.Tensor:
        """The sharpness tau (inv_s)."""
        return torch.exp(self.log_s * 10.0).clamp(self.floor, self.max_inv_s)

    def alpha(self, sdf: torch.Tensor, true_cos: torch.Tensor, dists: torch.Tensor,
              cos_anneal_ratio: float = 1.0) -> torch.Tensor:
        """NeuS section opacities from the SDF at section midpoints and its slope along the ray.

        The slope is annealed from "always half-visible" to the true one (NeuS), which keeps early
        training stable; cos_anneal_ratio = 1 uses the true slope.
        """
        iter_cos = -(F.relu(-true_cos * 0.5 + 0.5) * (1.0 - cos_anneal_ratio) + F.relu(-true_cos) * cos_anneal_ratio)
        sdf_prev, sdf_next = section_sdf_bounds(sdf, iter_cos, dists)
        return neus_alpha(sdf_prev, sdf_next, self())

    def log_values(self) -> dict[str, torch.Tensor]:
        return {"inv_s": self().detach()}


def laplace_cdf(x: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Psi_beta(x): the CDF of a zero-mean Laplace distribution of scale beta (VolSDF eq. 2)."""
    return 0.5 + 0.5 * torch.sign(x) * -torch.expm1(-x.abs() / beta)


class LaplaceDensity(nn.Module):
    """VolSDF's density sigma(s) = alpha_d * Psi_beta(-s), alpha_d = 1 / beta, with a learnable beta.

    beta = |beta_param| + beta_min, as VolSDF's and MonoSDF's `LaplaceDensity` (model/density.py);
    section opacity = 1 - exp(-sigma * delta) (VolSDF eq. 9), sigma taken at each section's midpoint.
    """

    def __init__(self, init_beta: float = 0.1, beta_min: float = 1e-4) -> None:
        super().__init__()
        if init_beta <= 0 or beta_min < 0:
            raise ValueError(f"LaplaceDensity needs init_beta > 0 and beta_min >= 0, got {init_beta}, {beta_min}")
        self.beta_param = nn.Parameter(torch.tensor(float(init_beta)))
        self.beta_min = beta_min

    def set_progress(self, step: int, total_steps: int) -> None:
        """No schedule: beta is learned alone (VolSDF)."""

    def beta(self) -> torch.Tensor:
        return self.beta_param.abs() + self.beta_min

    def sigma(self, sdf: torch.Tensor) -> torch.Tensor:
        beta = self.beta()
        return laplace_cdf(-sdf, beta) / beta

    def alpha(self, sdf: torch.Tensor, true_cos: torch.Tensor, dists: torch.Tensor,
              cos_anneal_ratio: float = 1.0) -> torch.Tensor:
        """1 - exp(-sigma(s) * delta); the slope is not used (VolSDF's density is isotropic)."""
        return 1.0 - torch.exp(-self.sigma(sdf) * dists)

    def log_values(self) -> dict[str, torch.Tensor]:
        return {"beta": self.beta().detach()}
