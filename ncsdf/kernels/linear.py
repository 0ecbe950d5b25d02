"""The bf16 hidden layers' products on CPU with the bias added inside oneDNN's kernel.

Under bf16 autocast torch's CPU `linear(x, W, b)` is `addmm(b, x, W^T)`, which first writes b broadcast over the
whole (N, out) output and then lets oneDNN add the product to it: one more write and read of the output than the
product needs. oneDNN's linear primitive (`torch.ops.mkldnn._linear_pointwise`, which Inductor's CPU fusions call)
takes b as its bias: the same fp32 accumulator plus b, rounded once to bf16, so the same bits
(tests/test_linear.py), in 0.87x the time for a 65536 x 256 by 256 x 256 layer's forward on a Zen 4 CPU
(docs/performance.md).

The backward is addmm's own (torch's derivatives.yaml: `grad.mm(W)` for x, `grad.t().mm(x)` for W, the sum of grad
over the rows for b), written out and differentiable, so the eikonal loss's double backward runs through it and the
whole step computes the bits the plain path computes. Like autograd's node for addmm it skips the weight's and the
bias's gradients where the running backward does not go on to them (the SDF gradient's first backward asks only
for the input's): `torch._C._will_engine_execute_node` on their casts' nodes.

It is the only path of the bf16 hidden layers (the same bits as `F.linear` under autocast, which the tests compare
it with). Only bf16 products on CPU tensors take oneDNN's path; on CUDA `linear` adds the bias in cuBLAS's kernel.
"""

from __future__ import annotations

import torch
from torch import nn

def _onednn_bf16_available() -> bool:
    """Whether this torch has oneDNN's linear op and runs bf16 products on this CPU with oneDNN (AVX-512 or AMX:
    elsewhere torch's CPU addmm uses its own bf16 kernel, whose bits oneDNN's would not match)."""
    return (torch.backends.mkldnn.is_available() and hasattr(torch.ops.mkldnn, "_linear_pointwise")
            and bool(torch.ops.mkldnn._is_mkldnn_bf16_supported()))


ONEDNN_BF16 = _onednn_bf16_available()
MIN_ONEDNN_SIZE = 16 * 16 * 16  # torch's CPU addmm gives oneDNN the bf16 products with rows x in x out above this


def takes_onednn_path(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> bool:
    """Whether `hidden_linear` runs this product as `_OneDNNLinear`: the bits torch's addmm would compute with oneDNN
    (CPU tensors, oneDNN enabled, 2-D x, a bias, a product of the size torch gives oneDNN)."""
    return (ONEDNN_BF16 and torch.backends.mkldnn.enabled and x.device.type == "cpu"
            and x.dim() == 2 and bias is not None and x.shape[0] * x.shape[1] * weight.shape[0] > MIN_ONEDNN_SIZE)


def _with_node(t: torch.Tensor) -> torch.Tensor:
    """t, or for a leaf that needs a gradient a view of it, so that it has a node the backward can be asked about."""
    return t.view_as(t) if t.requires_grad and t.grad_fn is None else t


def _will_get_gradient(t: torch.Tensor) -> bool:
    """Whether the running backward goes on from `t` (given through `_with_node`)."""
    return t.grad_fn is not None and torch._C._will_engine_execute_node(t.grad_fn)


class _OneDNNLinear(torch.autograd.Function):
    """x W^T + b for bf16 x (N, in), W (out, in), b (out,), the bias in oneDNN's kernel; addmm's derivatives.
    With `relu`, ReLU(x W^T + b) with the ReLU in the kernel too, and ReLU's derivative from the output, as
    autograd's ReLU node takes it."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor, relu: bool) -> torch.Tensor:
        out = torch.ops.mkldnn._linear_pointwise(x, weight, bias, "relu" if relu else "none", [], "")
        ctx.save_for_backward(x, weight, bias, out if relu else None)
        return out

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        x, weight, bias, out = ctx.saved_tensors
        if out is not None:
            grad = torch.ops.aten.threshold_backward(grad, out, 0)
        want_x, want_weight, want_bias, _ = ctx.needs_input_grad
        grad_x = grad.mm(weight) if want_x and _will_get_gradient(x) else None
        grad_weight = grad.t().mm(x) if want_weight and _will_get_gradient(weight) else None
        grad_bias = grad.sum(0) if want_bias and _will_get_gradient(bias) else None
        return grad_x, grad_weight, grad_bias, None


def hidden_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None, relu: bool = False) -> torch.Tensor:
    """A hidden layer's product x W^T + b in bf16 (x 2-D), as `F.linear` under bf16 autocast computes it, and with
    `relu` the ReLU of it: on a CPU with oneDNN the bias (and the ReLU) inside oneDNN's product (the same bits: ReLU
    commutes with the rounding to bf16), else `F.linear` (and `relu`) itself."""
    if takes_onednn_path(x, weight, bias):
        # autocast's casts (a no-op for a bf16 x); a cast fp32 parameter has the cast's node
        x, weight, bias = (_with_node(t.to(torch.bfloat16)) for t in (x, weight, bias))
        return _OneDNNLinear.apply(x, weight, bias, relu)
    with torch.autocast(x.device.type, dtype=torch.bfloat16):
        z = nn.functional.linear(x, weight, bias)
    return torch.relu(z) if relu else z
