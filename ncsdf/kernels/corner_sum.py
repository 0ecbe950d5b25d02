"""The weighted sum of a grid cell's 8 corner features, `torch.bmm(w, v)`, with derivatives that avoid bmm's
outer products (the grids' trilinear interpolation, ncsdf/models/grid_encoding.py).

Autograd's bmm backward computes d/dv = w^T g as a batched (8 x 1) @ (1 x C) product, which the CPU's batched
matmul runs several times slower than the same outer product as a broadcast multiply; the eikonal loss's double
backward adds a second one. `corner_sum(w, v)` computes bmm's value and bmm's own formulas for every derivative,
each outer product as a broadcast multiply (one rounded product per element either way), so that values and
gradients of any order are bitwise those of `torch.bmm` (tests/test_corner_sum.py). The two Functions are each
other's derivative, so that any order of derivative stays differentiable. The sum runs in its inputs' precision
(fp32 for the grids) also inside an outer autocast, whose bf16 the backward would not share.
"""

from __future__ import annotations

import torch
from torch.autograd import Function


def _bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """torch.bmm in the inputs' precision, also inside an outer autocast (whose bf16 the backward would not share)."""
    with torch.autocast(a.device.type, enabled=False):
        return torch.bmm(a, b)


def _outer(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(M, 1, K), (M, 1, C) -> a^T b (M, K, C), as a broadcast multiply."""
    return a.transpose(1, 2) * b


class _CornerSum(Function):
    """w (M, 1, 8), v (M, 8, C) -> w v (M, 1, C)."""

    @staticmethod
    def forward(ctx, w: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(w, v)
        return _bmm(w, v)

    @staticmethod
    def backward(ctx, g: torch.Tensor):
        w, v = ctx.saved_tensors
        grad_w = _CornerDot.apply(g, v) if ctx.needs_input_grad[0] else None
        grad_v = _outer(w, g) if ctx.needs_input_grad[1] else None
        return grad_w, grad_v


class _CornerDot(Function):
    """g (M, 1, C), v (M, 8, C) -> g v^T (M, 1, 8): the corner sum's derivative w.r.t. its weights."""

    @staticmethod
    def forward(ctx, g: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(g, v)
        return _bmm(g, v.transpose(1, 2))

    @staticmethod
    def backward(ctx, gg: torch.Tensor):
        g, v = ctx.saved_tensors
        grad_g = _CornerSum.apply(gg, v) if ctx.needs_input_grad[0] else None
        grad_v = _outer(gg, g) if ctx.needs_input_grad[1] else None
        return grad_g, grad_v


def corner_sum(w: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Corner weights (M, 1, 8) and corner features (M, 8, C) -> their weighted sum (M, 1, C), as `torch.bmm`."""
    return _CornerSum.apply(w, v)
