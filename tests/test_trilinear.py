"""trilinear=explicit (the grids' interpolation with hand-written derivatives) against autograd's.

The plain path is autograd through `corner_weights` and the weighted corner sum; the explicit path must give
the same features, SDF gradient (first derivative) and eikonal parameter gradients (second derivative), and
compute the derivatives w.r.t. the sample points only when something uses them."""

from __future__ import annotations

import pytest
import torch
from hydra.utils import instantiate

import ncsdf.models.trilinear as tri
from ncsdf.models.grid_encoding import MultiResGrid, corner_weights
from tests.conftest import compose_config


def plain_trilinear(frac: torch.Tensor, corners: torch.Tensor) -> torch.Tensor:
    w = corner_weights(torch.stack([1.0 - frac, frac], dim=-1))
    return (w[:, :, None] * corners).sum(1)


def test_values_and_derivatives_equal_autograds_in_float64():
    torch.manual_seed(0)
    frac = torch.rand(7, 3, dtype=torch.float64, requires_grad=True)
    corners = torch.randn(7, 8, 3, dtype=torch.float64, requires_grad=True)
    torch.testing.assert_close(tri.trilinear(frac, corners), plain_trilinear(frac, corners), rtol=1e-12, atol=1e-12)
    assert torch.autograd.gradcheck(tri.trilinear, (frac, corners))
    assert torch.autograd.gradgradcheck(tri.trilinear, (frac, corners))
    # the weights' derivatives are those of the plain expression
    jac = torch.autograd.functional.jacobian(lambda f: corner_weights(torch.stack([1.0 - f, f], -1)), frac[0].detach())
    torch.testing.assert_close(tri.weight_derivatives(frac[:1].detach())[0], jac.T)


def eikonal_backward(grid: MultiResGrid, x0: torch.Tensor, head: torch.Tensor, prune: bool):
    """A decoder-like nonlinearity on the features, the SDF gradient, sdf^2 + eikonal + feature terms."""
    x = x0.clone().requires_grad_(True)
    feat = grid(x)
    sdf = torch.tanh(feat @ head)
    (grad,) = torch.autograd.grad(sdf, x, torch.ones_like(sdf), create_graph=True)
    loss = (sdf**2).sum() + ((grad.norm(dim=-1) - 1.0) ** 2).sum() + 0.1 * (feat**2).sum()
    grid.table.grad = None
    loss.backward(inputs=[grid.table]) if prune else loss.backward()
    return feat.detach(), grad.detach(), grid.table.grad, x.grad


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-12), (torch.float32, 2e-5)])
@pytest.mark.parametrize("prune", [False, True])
def test_grid_features_gradients_and_eikonal_parameter_gradients(dtype, tol, prune):
    torch.manual_seed(0)
    # dense and hashed levels (4^3 .. 24^3 cells, 2^10 rows per level), a table far from zero
    plain = MultiResGrid(4, 2, 4, 24, 10, init_std=0.5).to(dtype)
    explicit = MultiResGrid(4, 2, 4, 24, 10, init_std=0.5, trilinear="explicit").to(dtype)
    explicit.load_state_dict(plain.state_dict())
    assert plain.level_hashed[-1] and not plain.level_hashed[0]
    x0 = (torch.rand(300, 3, dtype=dtype) * 2.2 - 1.1)  # some outside the bound: clamped
    head = torch.randn(plain.out_dim, 1, dtype=dtype)
    a, b = eikonal_backward(plain, x0, head, prune), eikonal_backward(explicit, x0, head, prune)
    for name, u, v in zip(["features", "sdf gradient", "table gradient"], a[:3], b[:3]):
        torch.testing.assert_close(v, u, rtol=tol, atol=tol * float(u.abs().max()), msg=lambda m, n=name: f"{n}: {m}")
    assert float(a[2].abs().max()) > 1.0  # the table did receive gradients
    if prune:
        assert a[3] is None and b[3] is None
    else:  # the second derivative w.r.t. the points (the weights' mixed partials)
        torch.testing.assert_close(b[3], a[3], rtol=tol, atol=tol * float(a[3].abs().max()))


def test_derivatives_for_the_points_are_skipped_when_nothing_uses_them(monkeypatch):
    """The loss's backward into the parameters only does not take the weights' second derivatives."""
    calls = []
    hessians = tri.weight_hessians
    monkeypatch.setattr(tri, "weight_hessians", lambda frac: calls.append(1) or hessians(frac))
    torch.manual_seed(0)
    grid = MultiResGrid(3, 2, 4, 16, 10, init_std=0.5, trilinear="explicit")
    x0, head = torch.rand(64, 3) * 2 - 1, torch.randn(grid.out_dim, 1)
    eikonal_backward(grid, x0, head, prune=True)
    assert calls == []
    eikonal_backward(grid, x0, head, prune=False)
    assert calls == [1]


@pytest.mark.parametrize("geometry", ["grid", "hybrid"])
def test_the_switch_reaches_the_geometrys_grid(geometry):
    cfg = compose_config([f"geometry={geometry}", "trilinear=explicit", "size=tiny"])
    model = instantiate(cfg.geometry)
    grid = model.encoding if geometry == "grid" else model.grid
    assert grid.trilinear == "explicit"
    default = instantiate(compose_config([f"geometry={geometry}", "size=tiny"]).geometry)
    assert (default.encoding if geometry == "grid" else default.grid).trilinear == "autograd"
    with pytest.raises(ValueError, match="trilinear must be one of"):
        MultiResGrid(2, 2, 4, 8, 10, trilinear="fast")

