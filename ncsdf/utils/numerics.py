"""Process-wide float settings that training relies on."""

from __future__ import annotations

import torch


def flush_denormals(enabled: bool = True) -> bool:
    """Treat subnormal floats as zero on CPU; returns whether the CPU supports it (x86 SSE3).

    Late in training, NeuS weights and transmittances underflow into the subnormal range, where
    x86 arithmetic is many times slower: a trained default model's CPU step was 1.2-1.4x slower
    without flushing (benchmarks/step_profile.py --checkpoint ... [--keep-denormals]). Values below
    1.2e-38 change nothing that is rendered or optimised. No effect on CUDA.
    """
    return bool(torch.set_flush_denormal(enabled))


FLOAT32_MATMUL_PRECISIONS = ("highest", "high", "medium")


def float32_matmul_precision(setting: str = "highest") -> None:
    """torch's precision for float32 matrix products (`float32_matmul_precision`): `highest` is exact fp32 (torch's
    default); `high` lets NVIDIA GPUs from Ampere on compute them in TF32 and `medium` in bf16 (torch's rules, which
    may also apply on CPUs with native bf16). The hidden layers under `hidden_precision: bf16` are bf16 anyway; this
    reaches the fp32 ones: every input and output layer, and the whole exact path."""
    if setting not in FLOAT32_MATMUL_PRECISIONS:
        raise ValueError(f"float32_matmul_precision must be one of {FLOAT32_MATMUL_PRECISIONS}, got {setting!r}")
    torch.set_float32_matmul_precision(setting)
