"""NeuS variance: the learnable sharpness tau (inv_s) of the logistic CDF Phi_tau."""

from __future__ import annotations

import math

import torch
from torch import nn


class Variance(nn.Module):
    """inv_s = exp(10 * log_s), clamped from below so a falling tau cannot blur the surface away."""

    def __init__(self, init_inv_s: float = 20.0, min_inv_s: float = 1.0, max_inv_s: float = 1e4) -> None:
        super().__init__()
        self.log_s = nn.Parameter(torch.tensor(math.log(init_inv_s) / 10.0))
        self.min_inv_s = min_inv_s
        self.max_inv_s = max_inv_s

    def forward(self) -> torch.Tensor:
        return torch.exp(self.log_s * 10.0).clamp(self.min_inv_s, self.max_inv_s)
