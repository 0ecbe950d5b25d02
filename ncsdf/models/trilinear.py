"""Trilinear blending of cell corners with its own first and second derivatives (`geometry.trilinear=fused`).

`trilinear(frac, corners)` = sum_c w_c(frac) corners_c, the grid encoding's interpolation, for M cells:
`frac` (M, 3) the position inside each cell, `corners` (M, 8, C) the gathered corner features. Autograd
on the plain expression (`corner_weights` then a weighted sum) differentiates the product of the three
per-axis factors through broadcasts and reductions and, in the eikonal loss's double backward, again
through their derivatives. Here both derivatives are written out:

- backward (the SDF gradient, d/dfrac): dw_c/dfrac . (corners_c . g), and the corner gradient w_c g;
- its backward (the eikonal loss's d/dparams): with v_c = dw_c/dfrac . gg, the corner gradient v_c g and
  the gradient of the incoming g, sum_c v_c corners_c; the second derivative w.r.t. frac (the trilinear
  weights' mixed partials) only when something needs it.

Each derivative is computed only when the autograd engine will use it: the SDF gradient's backward needs
only d/dfrac, the loss's backward only the corner and g gradients (`NeuSSystem.backward` prunes the paths
to the sample points). Values and both derivatives equal autograd's on the plain expression to float
rounding (tests/test_trilinear.py).
"""

from __future__ import annotations

import torch

_SIGN = (-1.0, 1.0)  # d/dfrac of the per-axis factors [1 - frac, frac]


def _outer(a: torch.Tensor, b: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """Per-axis factors (M, 2) each -> their products for the 8 corners (M, 8), x-major (`_CORNERS` order)."""
    return (a[:, :, None, None] * b[:, None, :, None] * c[:, None, None, :]).reshape(-1, 8)


def _factors(frac: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
    """frac (M, 3) -> the per-axis factors [1 - frac, frac] (3 x (M, 2)) and the constant [-1, 1] (1, 2)."""
    f = torch.stack([1.0 - frac, frac], dim=-1)  # (M, 3, 2)
    return [f[:, 0], f[:, 1], f[:, 2]], frac.new_tensor(_SIGN)[None]


def weights(frac: torch.Tensor) -> torch.Tensor:
    """Trilinear weights (M, 8)."""
    (a, b, c), _ = _factors(frac)
    return _outer(a, b, c)


def weight_derivatives(frac: torch.Tensor) -> torch.Tensor:
    """d w_c / d frac_d (M, 3, 8): one axis's factor replaced by its derivative [-1, 1]."""
    (a, b, c), s = _factors(frac)
    s = s.expand_as(a)
    return torch.stack([_outer(s, b, c), _outer(a, s, c), _outer(a, b, s)], dim=1)


def weight_hessians(frac: torch.Tensor) -> torch.Tensor:
    """d^2 w_c / d frac_d d frac_e (M, 3, 3, 8): zero on the diagonal (linear in each axis)."""
    (a, b, c), s = _factors(frac)
    s = s.expand_as(a)
    h = frac.new_zeros(frac.shape[0], 3, 3, 8)
    h[:, 0, 1] = h[:, 1, 0] = _outer(s, s, c)
    h[:, 0, 2] = h[:, 2, 0] = _outer(s, b, s)
    h[:, 1, 2] = h[:, 2, 1] = _outer(a, s, s)
    return h


def _will_use(ctx_input: torch.Tensor | None, needs: bool) -> bool:
    """Whether this backward's gradient for an input will be used: the engine executes the input's node
    (a non-leaf), or the input requires grad (a leaf, whose gradient is accumulated)."""
    if not needs:
        return False
    node = None if ctx_input is None else ctx_input.grad_fn
    return True if node is None else torch._C._will_engine_execute_node(node)


class _Trilinear(torch.autograd.Function):
    @staticmethod
    def forward(ctx, frac: torch.Tensor, corners: torch.Tensor) -> torch.Tensor:
        ctx.save_for_backward(frac, corners)
        return torch.bmm(weights(frac)[:, None, :], corners)[:, 0]

    @staticmethod
    def backward(ctx, g: torch.Tensor):
        frac, corners = ctx.saved_tensors
        need_frac = _will_use(frac, ctx.needs_input_grad[0])
        need_corners = _will_use(corners, ctx.needs_input_grad[1])
        return _TrilinearBackward.apply(frac, corners, g, need_frac, need_corners)


class _TrilinearBackward(torch.autograd.Function):
    """(frac, corners, g) -> (d/dfrac, d/dcorners) of sum_c w_c corners_c . g; differentiable once more."""

    @staticmethod
    def forward(ctx, frac, corners, g, need_frac: bool, need_corners: bool):
        ctx.save_for_backward(frac, corners, g)
        grad_frac = grad_corners = None
        if need_frac:  # dw_c/dfrac . (corners_c . g)
            dots = torch.bmm(corners, g[:, :, None])  # (M, 8, 1)
            grad_frac = torch.bmm(weight_derivatives(frac), dots)[..., 0]
        if need_corners:
            grad_corners = weights(frac)[:, :, None] * g[:, None, :]
        ctx.computed = (need_frac, need_corners)
        return grad_frac, grad_corners

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, gg_frac, gg_corners):
        frac, corners, g = ctx.saved_tensors
        has_frac = ctx.computed[0] and gg_frac is not None
        has_corners = ctx.computed[1] and gg_corners is not None
        need = [_will_use(t, n) for t, n in zip((frac, corners, g), ctx.needs_input_grad[:3])]
        grad_frac = grad_corners = grad_g = None
        if has_frac:
            v = torch.bmm(gg_frac[:, None, :], weight_derivatives(frac))[:, 0]  # (M, 8): dw_c/dfrac . gg
            if need[2]:
                grad_g = torch.bmm(v[:, None, :], corners)[:, 0]
            if need[1]:
                grad_corners = v[:, :, None] * g[:, None, :]
            if need[0]:  # sum_d gg_d sum_c d^2 w_c / dfrac_d dfrac_e (corners_c . g)
                dots = torch.bmm(corners, g[:, :, None])[..., 0]  # (M, 8)
                grad_frac = torch.einsum("md,mdec,mc->me", gg_frac, weight_hessians(frac), dots)
        if has_corners:  # the corner gradient w_c g, differentiated w.r.t. g and frac
            if need[2]:
                term = torch.bmm(weights(frac)[:, None, :], gg_corners)[:, 0]
                grad_g = term if grad_g is None else grad_g + term
            if need[0]:
                term = torch.bmm(weight_derivatives(frac), torch.bmm(gg_corners, g[:, :, None]))[..., 0]
                grad_frac = term if grad_frac is None else grad_frac + term
        return grad_frac, grad_corners, grad_g, None, None


def trilinear(frac: torch.Tensor, corners: torch.Tensor) -> torch.Tensor:
    """sum_c w_c(frac) corners_c: frac (M, 3), corners (M, 8, C) -> (M, C), with hand-written derivatives."""
    return _Trilinear.apply(frac, corners)
