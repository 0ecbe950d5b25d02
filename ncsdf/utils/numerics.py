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
