"""What this machine computes fast: the checks behind `hidden_precision: auto` and the fused Softplus (ncsdf/compute.py).

`device_type` None means where training runs by default: the GPU when one is visible (Lightning's
`accelerator: auto`), else the CPU.
"""

from __future__ import annotations

import functools
import importlib.util

import torch


def training_device_type(device_type: str | None = None) -> str:
    """`device_type`, or for None where training runs by default: "cuda" when a GPU is visible, else "cpu"."""
    if device_type is None:
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device_type


@functools.cache
def native_bf16(device_type: str | None = None) -> bool:
    """Whether bf16 matmuls run natively: a CUDA GPU with bf16 (compute capability 8.0 or newer), a CPU with
    AMX-BF16 or AVX512-BF16. Elsewhere bf16 is emulated and slower than fp32."""
    if training_device_type(device_type) == "cuda":
        return torch.cuda.is_available() and bool(torch.cuda.is_bf16_supported(including_emulation=False))
    capabilities = torch.cpu.get_capabilities()
    return bool(capabilities.get("amx_bf16") or capabilities.get("avx512_bf16"))


@functools.cache
def kernel_compiler(device_type: str | None = None) -> bool:
    """Whether torch.compile can build kernels: Triton for a CUDA GPU, a C++ compiler for the CPU."""
    if training_device_type(device_type) == "cuda":
        return importlib.util.find_spec("triton") is not None
    from torch._inductor.cpp_builder import get_cpp_compiler
    from torch._inductor.exc import InvalidCxxCompiler

    try:
        get_cpp_compiler()
    except InvalidCxxCompiler:
        return False
    return True
