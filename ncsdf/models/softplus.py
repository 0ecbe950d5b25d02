"""Softplus(beta) with its own first and second derivatives: the activation of every SDF network.

The eikonal and normal losses differentiate the SDF gradient, so each Softplus is differentiated twice.
PyTorch's native double backward of `softplus` recomputes the sigmoid several times and runs a chain of
separate elementwise kernels (threshold masks, products, casts); with 256-wide layers under bf16 that
elementwise work costs more than the matmuls. `FusedSoftplus` keeps only z and computes each derivative
order in one pass from it, s = sigmoid(beta z) recomputed in fp32 inside the kernel:

    h = softplus(z)              dh/dz = s              d(g * s)/dz = g * beta * s * (1 - s)

(Reading z costs what reading a saved s would; it saves writing s, and under bf16 it keeps the curvature
s (1 - s) exact where s is within bf16's spacing of 1.) A change of precision between layers (fp32 input
layer -> bf16 hidden layers -> fp32 output layer) happens inside the kernels too: `forward(z, out_dtype)`.

Its three elementwise kernels are compiled by `torch.compile` (one fused loop each) when `compile=True`;
`compile=False` runs the same formulas eagerly (the reference for the compiled kernels' tests). Values and
derivatives equal `nn.Softplus(beta)`'s (tests/test_softplus.py): softplus's own threshold (linear above
beta z > 20) is kept, and its derivative there is sigmoid's, within 2e-9 of 1.

Choose with the top-level `softplus: auto | native | fused` (conf/config.yaml); `native` is nn.Softplus; `auto`
(the default) is `fused` under bf16 hidden layers where torch.compile can build kernels, where it was measured
faster, and `native` elsewhere (with fp32 layers on the default's narrow networks fused was slower:
docs/results.md, "The value kernel as torch's own softplus").
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from ncsdf.utils.hardware import kernel_compiler
from ncsdf.utils.kernels import KernelSet

SOFTPLUS_IMPLS = ("native", "fused", "auto")
THRESHOLD = 20.0  # nn.Softplus's: linear above beta * z > 20


def _wide(t: torch.Tensor) -> torch.Tensor:
    """t in at least fp32 (bf16 and fp16 inputs are computed in fp32; fp64 stays fp64)."""
    return t.to(torch.promote_types(t.dtype, torch.float32))


def _softplus(z: torch.Tensor, beta: float, out_dtype: torch.dtype) -> torch.Tensor:
    """softplus_beta(z) in out_dtype, computed in at least fp32. torch's softplus, whose compiled loop is cheaper
    than the formula spelt out (where / log1p / exp): docs/results.md, "The value kernel as torch's own softplus"."""
    return nn.functional.softplus(_wide(z), beta, THRESHOLD).to(out_dtype)


def _gate(grad: torch.Tensor, z: torch.Tensor, beta: float) -> torch.Tensor:
    """First derivative: grad * s(z), in z's dtype."""
    return (_wide(grad) * torch.sigmoid(_wide(z) * beta)).to(z.dtype)


def _gate_backward(grad_out: torch.Tensor, grad: torch.Tensor, z: torch.Tensor,
                   beta: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Derivatives of grad * s(z): with respect to grad (grad_out * s, in grad's dtype) and to z
    (grad_out * grad * beta s (1-s), in z's dtype)."""
    sf = torch.sigmoid(_wide(z) * beta)
    d_grad = _wide(grad_out) * sf
    d_z = d_grad * _wide(grad) * (beta * (1.0 - sf))
    return d_grad.to(grad.dtype), d_z.to(z.dtype)


_SOURCES = {"act": _softplus, "gate": _gate, "gate_backward": _gate_backward}


def kernel_set(compiled: bool) -> KernelSet:
    """The three elementwise kernels, eager or compiled."""
    return KernelSet(_SOURCES, compiled, switch="softplus=fused", fallback="softplus=native (the same values, eager)")


_EAGER = kernel_set(compiled=False)
_COMPILED = kernel_set(compiled=True)


class _Gate(torch.autograd.Function):
    """g * s(z), the Softplus backward, itself differentiable once more (for the eikonal loss)."""

    @staticmethod
    def forward(ctx, grad, z, beta, kernels):
        ctx.save_for_backward(grad, z)
        ctx.beta, ctx.kernels = beta, kernels
        return kernels["gate"](grad, z, beta)

    @staticmethod
    def backward(ctx, grad_out):
        grad, z = ctx.saved_tensors
        d_grad, d_z = ctx.kernels["gate_backward"](grad_out, grad, z, ctx.beta)
        return d_grad, d_z, None, None


class _Softplus(torch.autograd.Function):
    @staticmethod
    def forward(ctx, z, beta, kernels, out_dtype):
        ctx.save_for_backward(z)
        ctx.beta, ctx.kernels = beta, kernels
        return kernels["act"](z, beta, out_dtype)

    @staticmethod
    def backward(ctx, grad):
        (z,) = ctx.saved_tensors
        return _Gate.apply(grad, z, ctx.beta, ctx.kernels), None, None, None


class FusedSoftplus(nn.Module):
    """Softplus(beta) with its derivatives computed from the saved z; `compile=True` fuses its kernels."""

    def __init__(self, beta: float = 100.0, compile: bool = True) -> None:
        super().__init__()
        self.beta = float(beta)
        self.kernels = _COMPILED if compile else _EAGER

    def forward(self, z: torch.Tensor, out_dtype: torch.dtype | None = None) -> torch.Tensor:
        """softplus(z) in `out_dtype` (default z's): the dtype the next layer reads, so a change of
        precision between layers (fp32 input layer -> bf16 hidden -> fp32 output layer) happens inside
        the fused kernel, forward and backward, instead of as separate cast passes."""
        out_dtype = z.dtype if out_dtype is None else out_dtype
        if not (torch.is_grad_enabled() and z.requires_grad):
            # No derivative will be taken (up-sampling, validation, mesh export): the native kernel alone.
            return nn.functional.softplus(z, self.beta).to(out_dtype)
        # Under autocast z arrives in bf16 from the previous Linear; the kernels compute in fp32.
        with torch.autocast(z.device.type, enabled=False):
            return _Softplus.apply(z, self.beta, self.kernels, out_dtype)

    def extra_repr(self) -> str:
        return f"beta={self.beta}, compiled={self.kernels.compiled}"


def resolve_softplus(impl: str, hidden_precision: str, device_type: str | None = None) -> str:
    """`impl`, or for "auto": fused with bf16 hidden layers (`hidden_precision`, already resolved) where
    torch.compile can build kernels for `device_type` (None: the GPU if there is one, else the CPU), else native."""
    if impl not in SOFTPLUS_IMPLS:
        raise ValueError(f"softplus must be one of {SOFTPLUS_IMPLS}, got {impl!r}")
    if impl == "auto":
        return "fused" if hidden_precision == "bf16" and kernel_compiler(device_type) else "native"
    return impl


def softplus_factory(beta: float, impl: str, hidden_precision: str = "fp32") -> Callable[[], nn.Module]:
    """A constructor of the chosen Softplus: `native` (nn.Softplus), `fused` (FusedSoftplus, compiled) or `auto`
    (`resolve_softplus` with the network's resolved `hidden_precision`)."""
    if resolve_softplus(impl, hidden_precision) == "native":
        return lambda: nn.Softplus(beta=beta)
    return lambda: FusedSoftplus(beta=beta, compile=True)
