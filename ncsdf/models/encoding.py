"""Frequency (NeRF) positional encoding."""

from __future__ import annotations

import torch
from torch import nn


class FrequencyEncoding(nn.Module):
    """x -> [x, sin(2^k x), cos(2^k x)] for k < num_frequencies (the identity part first)."""

    def __init__(self, in_dim: int = 3, num_frequencies: int = 6, include_input: bool = True) -> None:
        super().__init__()
        self.in_dim = in_dim
        self.num_frequencies = num_frequencies
        self.include_input = include_input
        self.register_buffer("freqs", 2.0 ** torch.arange(num_frequencies, dtype=torch.float32), persistent=False)

    @property
    def out_dim(self) -> int:
        return self.in_dim * (int(self.include_input) + 2 * self.num_frequencies)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        parts = [x] if self.include_input else []
        if self.num_frequencies > 0:
            scaled = x[..., None, :] * self.freqs[:, None]  # (..., F, D)
            parts.append(torch.sin(scaled).flatten(-2))
            parts.append(torch.cos(scaled).flatten(-2))
        return torch.cat(parts, dim=-1)
