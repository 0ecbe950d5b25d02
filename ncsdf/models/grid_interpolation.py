"""Trilinear interpolation of grid-table rows with its own derivatives and fused kernels (`grid_interpolation: fused`).

`interpolate(table, frac, rows)` = sum_k w_k(frac) table[rows_k] for M cells: `frac` (M, 3) the position inside
each cell, `rows` (M, 8) the table rows of its 8 corners (`MultiResGrid` order: x-major), `table` (R, C).
Autograd on the plain expression (gather, `corner_weights`, a weighted sum) materialises the (M, 8, C) corner
features and their gradients and differentiates the weights' products through broadcasts and reductions,
twice in the eikonal loss's double backward: a third of the default step. Here each derivative is one loop
that reads the corners straight from the table and computes the weights in place:

- value: sum_k w_k table[rows_k];
- backward (the SDF gradient and the features' loss): d/dfrac = sum_k dw_k/dfrac <table[rows_k], g>, and
  d/dtable, the scatter-add of w_k g into rows_k;
- its backward (the eikonal loss): with v_k = sum_a gg_a dw_k/dfrac_a, d/dg = sum_k v_k table[rows_k] and
  d/dtable the scatter-add of v_k g; the weights' mixed partials (d/dfrac) only when something uses them.

Each derivative is computed only when the autograd engine will use it. The kernels are compiled by torch.compile
(`COMPILED`); the scatter-adds run on one thread, so they are deterministic and add in the order of torch's own
`scatter_add_` (a parallel scatter would need atomic adds, whose order changes from run to run). `EAGER` runs
the same formulas without compiling them, the reference for the compiled kernels' tests. Values and
derivatives equal autograd's on the plain expression to float rounding (tests/test_grid_interpolation.py).
"""

from __future__ import annotations

import torch

from ncsdf.utils.kernels import KernelSet

GRID_INTERPOLATIONS = ("autograd", "fused")
# The cell's 8 corners as (x, y, z) offsets, x-major: the order of the table rows and weights, here and in MultiResGrid.
CORNER_OFFSETS = [(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)]
SWITCH, FALLBACK = "grid_interpolation=fused", "grid_interpolation=autograd (the same values, plain autograd)"


def _products(fx, fy, fz) -> list[torch.Tensor]:
    """Per-axis factor pairs (lo, hi), each (M, 1) or a number -> the 8 corners' products."""
    return [fx[i] * fy[j] * fz[k] for i, j, k in CORNER_OFFSETS]


def _axes(frac: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """frac (M, 3) -> per-axis linear factors [(1 - f, f)] with f (M, 1)."""
    return [(1.0 - frac[:, a : a + 1], frac[:, a : a + 1]) for a in range(3)]


_SLOPE = (-1.0, 1.0)  # d/dfrac of the factors (1 - f, f)


def _weights(frac: torch.Tensor) -> list[torch.Tensor]:
    return _products(*_axes(frac))


def _weight_derivatives(frac: torch.Tensor) -> list[list[torch.Tensor]]:
    """dw_k / dfrac_a for a = 0, 1, 2: one axis's factors replaced by their slope."""
    ax = _axes(frac)
    return [_products(*[_SLOPE if b == a else ax[b] for b in range(3)]) for a in range(3)]


def _directional(frac: torch.Tensor, gg: torch.Tensor) -> list[torch.Tensor]:
    """v_k = sum_a gg_a dw_k/dfrac_a: the weights' derivative along gg (M, 3)."""
    d = _weight_derivatives(frac)
    return [sum(gg[:, a : a + 1] * d[a][k] for a in range(3)) for k in range(8)]


def _gather(table: torch.Tensor, rows: torch.Tensor, weights: list[torch.Tensor]) -> torch.Tensor:
    out = table[rows[:, 0]] * weights[0]
    for k in range(1, 8):
        out = out + table[rows[:, k]] * weights[k]
    return out


def _dots(table: torch.Tensor, rows: torch.Tensor, g: torch.Tensor) -> list[torch.Tensor]:
    """<table[rows_k], g> per corner, each (M, 1)."""
    return [(table[rows[:, k]] * g).sum(-1, keepdim=True) for k in range(8)]


def _scatter(rows: torch.Tensor, weights: list[torch.Tensor], g: torch.Tensor, num_rows: int) -> torch.Tensor:
    values = torch.stack([w * g for w in weights], dim=1).reshape(-1, g.shape[-1])
    out = torch.zeros(num_rows, g.shape[-1], dtype=g.dtype, device=g.device)
    return out.index_put_((rows.reshape(-1),), values, accumulate=True)


def value(table, rows, frac):
    """sum_k w_k table[rows_k] (M, C)."""
    return _gather(table, rows, _weights(frac))


def frac_gradient(table, rows, frac, g):
    """d/dfrac of <value, g> (M, 3)."""
    dots = _dots(table, rows, g)
    d = _weight_derivatives(frac)
    return torch.cat([sum(d[a][k] * dots[k] for k in range(8)) for a in range(3)], dim=-1)


def table_gradient(rows, frac, g, num_rows: int):
    """d/dtable of <value, g>: w_k g scatter-added into rows_k (num_rows, C)."""
    return _scatter(rows, _weights(frac), g, num_rows)


def directional_value(table, rows, frac, gg):
    """sum_k v_k table[rows_k] with v_k = sum_a gg_a dw_k/dfrac_a (M, C)."""
    return _gather(table, rows, _directional(frac, gg))


def directional_table_gradient(rows, frac, gg, g, num_rows: int):
    """v_k g scatter-added into rows_k (num_rows, C)."""
    return _scatter(rows, _directional(frac, gg), g, num_rows)


def frac_hessian(table, rows, frac, gg, g):
    """sum_a gg_a d^2/dfrac_a dfrac_b of <value, g> (M, 3): the weights' mixed partials (zero for a = b)."""
    dots = _dots(table, rows, g)
    ax = _axes(frac)
    out = []
    for b in range(3):
        terms = []
        for a in range(3):
            if a == b:
                continue
            h = _products(*[_SLOPE if c in (a, b) else ax[c] for c in range(3)])
            terms.append(gg[:, a : a + 1] * sum(h[k] * dots[k] for k in range(8)))
        out.append(terms[0] + terms[1])
    return torch.cat(out, dim=-1)


_SOURCES = {"value": value, "frac_gradient": frac_gradient, "table_gradient": table_gradient,
            "directional_value": directional_value, "directional_table_gradient": directional_table_gradient,
            "frac_hessian": frac_hessian}
_ONE_THREAD = {"cpp.threads": 1}  # the scatter-adds: deterministic, in scatter_add_'s order


def kernel_set(compiled: bool) -> KernelSet:
    """The interpolation's kernels, eager or compiled."""
    return KernelSet(_SOURCES, compiled, switch=SWITCH, fallback=FALLBACK,
                     options={"table_gradient": _ONE_THREAD, "directional_table_gradient": _ONE_THREAD})


EAGER = kernel_set(compiled=False)
COMPILED = kernel_set(compiled=True)


def _alias(tensor: torch.Tensor) -> torch.Tensor:
    """A leaf that requires grad as a view of itself: the engine can say whether it will execute a view's node
    under `autograd.grad` (which the SDF gradient uses), not whether it will accumulate into a leaf."""
    return tensor.view_as(tensor) if tensor.requires_grad and tensor.grad_fn is None else tensor


def _will_use(tensor: torch.Tensor, needs: bool) -> bool:
    """Whether this backward's gradient for an input (a non-leaf: `_alias`) will be used: the engine executes its node."""
    return needs and bool(torch._C._will_engine_execute_node(tensor.grad_fn))


class _Interpolate(torch.autograd.Function):
    @staticmethod
    def forward(ctx, table, frac, rows, kernels):
        ctx.save_for_backward(table, frac, rows)
        ctx.kernels = kernels
        return kernels["value"](table, rows, frac)

    @staticmethod
    def backward(ctx, g):
        table, frac, rows = ctx.saved_tensors
        need_table = _will_use(table, ctx.needs_input_grad[0])
        need_frac = _will_use(frac, ctx.needs_input_grad[1])
        grad_table, grad_frac = _InterpolateBackward.apply(table, frac, rows, _alias(g), need_table, need_frac,
                                                           ctx.kernels)
        return grad_table, grad_frac, None, None


class _InterpolateBackward(torch.autograd.Function):
    """(table, frac, rows, g) -> (d/dtable, d/dfrac) of <value, g>, each only when asked; differentiable once more."""

    @staticmethod
    def forward(ctx, table, frac, rows, g, need_table: bool, need_frac: bool, kernels):
        ctx.save_for_backward(table, frac, rows, g)  # g itself: its gradient edge tells the backward what is used
        ctx.kernels, ctx.computed = kernels, (need_table, need_frac)
        g = g.contiguous()
        grad_table = kernels["table_gradient"](rows, frac, g, table.shape[0]) if need_table else None
        grad_frac = kernels["frac_gradient"](table, rows, frac, g) if need_frac else None
        return grad_table, grad_frac

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, gg_table, gg_frac):
        table, frac, rows, g = ctx.saved_tensors
        k = ctx.kernels
        need_table = _will_use(table, ctx.needs_input_grad[0])
        need_frac = _will_use(frac, ctx.needs_input_grad[1])
        need_g = _will_use(g, ctx.needs_input_grad[3])
        g = g.contiguous()
        d_table = d_frac = d_g = None

        def add(total, term):
            return term if total is None else total + term

        if ctx.computed[1] and gg_frac is not None:  # from d/dfrac = sum_k dw_k/dfrac <table[rows_k], g>
            gg_frac = gg_frac.contiguous()
            if need_g:
                d_g = k["directional_value"](table, rows, frac, gg_frac)
            if need_table:
                d_table = k["directional_table_gradient"](rows, frac, gg_frac, g, table.shape[0])
            if need_frac:
                d_frac = k["frac_hessian"](table, rows, frac, gg_frac, g)
        if ctx.computed[0] and gg_table is not None:  # from d/dtable = scatter of w_k g
            gg_table = gg_table.contiguous()
            if need_g:
                d_g = add(d_g, k["value"](gg_table, rows, frac))
            if need_frac:
                d_frac = add(d_frac, k["frac_gradient"](gg_table, rows, frac, g))
        return d_table, d_frac, None, d_g, None, None, None


def interpolate(table: torch.Tensor, frac: torch.Tensor, rows: torch.Tensor, kernels: KernelSet = COMPILED) -> torch.Tensor:
    """sum_k w_k(frac) table[rows_k]: table (R, C), frac (M, 3), rows (M, 8) -> (M, C), with fused derivatives
    (`kernels`: COMPILED, or EAGER for the same formulas without torch.compile)."""
    frac = frac.contiguous()
    if not (torch.is_grad_enabled() and (table.requires_grad or frac.requires_grad)):
        return kernels["value"](table, rows, frac)  # no derivative will be taken (up-sampling, validation, meshes)
    return _Interpolate.apply(_alias(table), _alias(frac), rows, kernels)


def check_grid_interpolation(impl: str) -> str:
    """`impl` if it is one of GRID_INTERPOLATIONS, else one clear error."""
    if impl not in GRID_INTERPOLATIONS:
        raise ValueError(f"grid_interpolation must be one of {GRID_INTERPOLATIONS}, got {impl!r}")
    return impl
