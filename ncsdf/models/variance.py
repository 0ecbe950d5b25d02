"""NeuS variance: the learnable sharpness tau (inv_s) of the logistic CDF Phi_tau."""

from __future__ import annotations

import math

import torch
from torch import nn


class Variance(nn.Module):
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
        return torch.exp(self.log_s * 10.0).clamp(self.floor, self.max_inv_s)
