"""Softplus(beta) with its own first and second derivatives: the activation of every SDF network.

The eikonal and normal losses differentiate the SDF gradient, so each Softplus is differentiated twice.
PyTorch's native double backward of `softplus` recomputes the sigmoid several times and runs a chain of
separate elementwise kernels (threshold masks, products, casts); with 256-wide layers under bf16 that
elementwise work costs more than the matmuls. `FusedSoftplus` computes the exponential once per activation,
in the forward kernel, and keeps in place of z one tensor of z's size (in at least fp32) from which every
derivative order follows by products alone:

    e = exp(-beta |z|)      h = max(z, 0) + log(1 + e) / beta      q = e / (1 + e) = sigmoid(-beta |z|)
    v = q for z >= 0 (at least 1e-30, so that v > 0 survives e's underflow), -q for z < 0
    s = dh/dz = 1 - |v| where v > 0, else |v|          s (1 - s) = |v| (1 - |v|)

v keeps the smaller of s and 1 - s, so the curvature s (1 - s) keeps its relative precision where s is within
fp32's spacing of 1. v is fp32 under bf16 layers too: a bf16 v (half the memory and traffic) rounds the slope
once more, which made a trained MLP's bf16 parameter gradients measurably further from the exact ones and cost
the MLP row F-score (docs/performance.md). The forward kernel writes h
and v; the three derivative kernels read v and do no transcendental arithmetic:

    first backward        g_z = g * s
    its backward          d g = g' * s,   d z = g' * g * beta s (1 - s)
    forward path's        d z += d h * s   (one kernel with the accumulation autograd would do as an add)

The last needs both gradients of z at once: `_Softplus` returns v as a second output and the first
backward's `_Gate` takes v where it would take z, so the gradient that `_Gate` gives "to v" is its gradient
with respect to z, and `_Softplus.backward` receives it together with d h. v never leaves this module.
A change of precision between layers (fp32 input layer -> bf16 hidden layers -> fp32 output layer) happens
inside the kernels too: `forward(z, out_dtype)`.

h uses log(1 + e) where log1p(e) would be exact for e below fp32's spacing at 1 (beta z < -16.6): there h is
below 6e-10 and comes out 0, an absolute error below 6e-10. With log the forward kernel, which also writes v,
costs what torch's softplus alone did (docs/performance.md); log1p made
it slower. Above beta z > 20 h is z, as nn.Softplus's threshold has it.

Its four elementwise kernels are compiled by `torch.compile` (one fused loop each) when `compile=True`;
`compile=False` runs the same formulas eagerly (the reference for the compiled kernels' tests). Values and
derivatives equal `nn.Softplus(beta)`'s (tests/test_softplus.py).

The compute policy (ncsdf/compute.py) puts it in place of nn.Softplus under `compute=fast` with bf16 hidden layers
where torch.compile can build kernels, where it was measured faster; elsewhere the networks keep nn.Softplus (with
fp32 layers on the default's narrow networks the fused kernels were slower: docs/performance.md).
"""

from __future__ import annotations

import torch
from torch import nn

from ncsdf.kernels.compile import KernelSet

THRESHOLD = 20.0  # nn.Softplus's: linear above beta * z > 20


def _wide(t: torch.Tensor) -> torch.Tensor:
    """t in at least fp32 (bf16 and fp16 inputs are computed in fp32; fp64 stays fp64)."""
    return t.to(torch.promote_types(t.dtype, torch.float32))


MIN_SIGMOID = 1e-30  # v's floor for z >= 0: a normal number in fp32 and bf16, so v > 0 survives exp's underflow


def _act(z: torch.Tensor, beta: float, out_dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """(softplus_beta(z) in out_dtype, v in at least fp32), both from one exponential computed in at least fp32."""
    zf = _wide(z)
    x = zf * beta
    e = torch.exp(-x.abs())
    d = 1.0 + e
    h = torch.where(x > THRESHOLD, zf, (torch.relu(x) + torch.log(d)) / beta)
    q = e / d
    return h.to(out_dtype), torch.where(x >= 0, q.clamp_min(MIN_SIGMOID), -q)


def _slope(v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(s, |v|): the Softplus's slope sigmoid(beta z) and the smaller of s and 1 - s."""
    vf = _wide(v)
    q = vf.abs()
    return torch.where(vf > 0, 1.0 - vf, q), q


def _gate(grad: torch.Tensor, v: torch.Tensor, z_dtype: torch.dtype) -> torch.Tensor:
    """First derivative: grad * s, in z's dtype."""
    s, _ = _slope(v)
    return (_wide(grad) * s).to(z_dtype)


def _gate_backward(grad_out: torch.Tensor, grad: torch.Tensor, v: torch.Tensor,
                   beta: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Derivatives of grad * s(z): with respect to grad (grad_out * s, in grad's dtype) and to z
    (grad_out * grad * beta s (1-s), in v's dtype: autograd hands it to `_Softplus.backward` as v's gradient)."""
    s, q = _slope(v)
    grad_out = _wide(grad_out)
    d_grad = grad_out * s
    d_z = grad_out * _wide(grad) * (beta * q * (1.0 - q))
    return d_grad.to(grad.dtype), d_z.to(v.dtype)


def _accumulate(grad_z: torch.Tensor, grad_h: torch.Tensor, v: torch.Tensor, z_dtype: torch.dtype) -> torch.Tensor:
    """z's whole gradient: grad_z (through the first backward's gate) + grad_h * s (through h), in z's dtype."""
    s, _ = _slope(v)
    return (_wide(grad_z) + _wide(grad_h) * s).to(z_dtype)


_SOURCES = {"act": _act, "gate": _gate, "gate_backward": _gate_backward, "accumulate": _accumulate}


def kernel_set(compiled: bool) -> KernelSet:
    """The four elementwise kernels, eager or compiled."""
    return KernelSet(_SOURCES, compiled, switch="the fused Softplus (compute=fast, bf16)",
                     fallback="compute=exact or hidden_precision=fp32")


_EAGER = kernel_set(compiled=False)
_COMPILED = kernel_set(compiled=True)


class _Gate(torch.autograd.Function):
    """g * s(z), the Softplus backward, itself differentiable once more (for the eikonal loss). It takes v in
    place of z: the gradient it returns for v is its gradient with respect to z (module docstring)."""

    @staticmethod
    def forward(ctx, grad, v, beta, kernels, z_dtype):
        ctx.save_for_backward(grad, v)
        ctx.beta, ctx.kernels = beta, kernels
        return kernels["gate"](grad, v, z_dtype)

    @staticmethod
    def backward(ctx, grad_out):
        grad, v = ctx.saved_tensors
        d_grad, d_z = ctx.kernels["gate_backward"](grad_out, grad, v, ctx.beta)
        return d_grad, d_z, None, None, None


class _Softplus(torch.autograd.Function):
    """z -> (h, v): v (module docstring) is the handle through which `_Gate` returns z's second-order gradient."""

    @staticmethod
    def forward(ctx, z, beta, kernels, out_dtype):
        h, v = kernels["act"](z, beta, out_dtype)
        ctx.set_materialize_grads(False)  # v has no gradient in the first backward: None, not a tensor of zeros
        ctx.save_for_backward(v)
        ctx.beta, ctx.kernels, ctx.z_dtype = beta, kernels, z.dtype
        return h, v

    @staticmethod
    def backward(ctx, grad_h, grad_v):
        (v,) = ctx.saved_tensors
        if grad_h is None:
            grad_z = None if grad_v is None else grad_v.to(ctx.z_dtype)
        elif grad_v is None:  # the first backward: differentiable again, through _Gate
            grad_z = _Gate.apply(grad_h, v, ctx.beta, ctx.kernels, ctx.z_dtype)
        elif torch.is_grad_enabled():  # a derivative of the second backward is asked for: the composite
            grad_z = grad_v.to(ctx.z_dtype) + _Gate.apply(grad_h, v, ctx.beta, ctx.kernels, ctx.z_dtype)
        else:  # the second backward: both gradients of z in one pass
            grad_z = ctx.kernels["accumulate"](grad_v, grad_h, v, ctx.z_dtype)
        return grad_z, None, None, None


class FusedSoftplus(nn.Module):
    """Softplus(beta) with its derivatives computed from the saved sigmoid v; `compile=True` fuses its kernels."""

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
            h, _ = _Softplus.apply(z, self.beta, self.kernels, out_dtype)
        return h

    def extra_repr(self) -> str:
        return f"beta={self.beta}, compiled={self.kernels.compiled}"
