"""corner_sum (the grid's weighted corner sum with broadcast outer products in its derivatives) against torch.bmm:
bitwise the same values and derivatives of first and second order in fp32, as training takes them (the SDF
gradient with create_graph, then the eikonal loss's backward into the table and the points), and gradcheck /
gradgradcheck in fp64."""

from __future__ import annotations

import pytest
import torch

from ncsdf.models import grid_encoding
from ncsdf.kernels.corner_sum import corner_sum
from ncsdf.models.grid_encoding import MultiResGrid


def weights_and_corners(m: int = 4096, channels: int = 4, rows_in_table: int = 3000, dtype=torch.float32):
    """Leaf tensors (x, table) and the corner rows: the weights are a smooth function of x, the corners gathered
    from the table with repeated rows (so that the table's gradient adds several contributions per row)."""
    g = torch.Generator().manual_seed(0)
    x = torch.rand(m, 8, generator=g, dtype=dtype).requires_grad_()
    table = torch.randn(rows_in_table, channels, generator=g, dtype=dtype).requires_grad_()
    rows = torch.randint(0, rows_in_table, (m * 8,), generator=g)
    return x, table, rows


def first_and_second_order(op, x, table, rows):
    """The value, d/dx of a function of it (create_graph, as the SDF gradient), then one backward of a loss on
    both (as the colour and eikonal losses): every tensor that training reads."""
    w = (x * x.sin()).reshape(-1, 1, 8)
    v = table.index_select(0, rows).reshape(-1, 8, table.shape[1])
    value = op(w, v)
    (grad_x,) = torch.autograd.grad(value.tanh().sum(), x, create_graph=True)
    ((value * value).sum() + (grad_x.square() * x).sum()).backward()
    return value, grad_x, table.grad, x.grad


def test_values_and_derivatives_bitwise_equal_bmm_in_float32():
    reference = first_and_second_order(torch.bmm, *weights_and_corners())
    fast = first_and_second_order(corner_sum, *weights_and_corners())
    for name, a, b in zip(("value", "d/dx", "table grad", "x grad"), reference, fast):
        assert a is not None and b is not None, name
        assert torch.equal(a, b), name


def test_gradcheck_and_gradgradcheck_in_float64():
    g = torch.Generator().manual_seed(1)
    w = torch.rand(5, 1, 8, generator=g, dtype=torch.float64, requires_grad=True)
    v = torch.randn(5, 8, 3, generator=g, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(corner_sum, (w, v))
    assert torch.autograd.gradgradcheck(corner_sum, (w, v))


def test_no_gradient_for_an_input_that_does_not_require_one():
    x, table, rows = weights_and_corners(m=64)
    v = table.detach().index_select(0, rows).reshape(-1, 8, table.shape[1])
    w = x.reshape(-1, 1, 8)
    corner_sum(w, v).sum().backward()
    assert x.grad is not None and torch.equal(x.grad, torch.bmm(torch.ones(64, 1, 4), v.transpose(1, 2)).reshape(64, 8))


@pytest.mark.parametrize("log2_hashmap_size", [19, 10])  # dense levels only; the finer levels hashed
def test_multires_grid_bitwise_equal_with_bmm(monkeypatch, log2_hashmap_size):
    """The whole grid encoding (autograd interpolation) as training differentiates it, with corner_sum and with
    torch.bmm in its place."""

    def run():
        torch.manual_seed(0)
        grid = MultiResGrid(num_levels=4, features_per_level=4, min_resolution=8, max_resolution=32,
                            log2_hashmap_size=log2_hashmap_size, init_std=0.1)
        x = (torch.rand(2000, 3) * 2.0 - 1.0).requires_grad_()
        feat = grid(x)
        sdf = feat.sum(-1) + feat.square().sum(-1)
        (grad_x,) = torch.autograd.grad(sdf.sum(), x, create_graph=True)
        (sdf.abs().mean() + (grad_x.norm(dim=-1) - 1.0).square().mean()).backward()
        return feat, grad_x, grid.table.grad, x.grad

    fast = run()
    monkeypatch.setattr(grid_encoding, "corner_sum", torch.bmm)
    reference = run()
    for name, a, b in zip(("features", "SDF gradient", "table grad", "x grad"), reference, fast):
        assert torch.equal(a, b), name


def test_inside_an_outer_bf16_autocast_the_sum_and_its_derivatives_stay_fp32():
    """An outer autocast (a trainer's bf16-mixed precision) would make bmm bf16 in the forward only; the grid's
    corner sum stays in its inputs' fp32 through both derivatives."""
    with torch.autocast("cpu", dtype=torch.bfloat16):
        fast = first_and_second_order(corner_sum, *weights_and_corners(m=256))
    reference = first_and_second_order(torch.bmm, *weights_and_corners(m=256))
    for a, b in zip(reference, fast):
        assert b.dtype == torch.float32 and torch.equal(a, b)
