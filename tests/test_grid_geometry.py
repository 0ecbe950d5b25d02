"""Multi-resolution grid encoding and GridGeometry: exact interpolation, gradcheck, FD, init."""

from __future__ import annotations

import pytest
import torch

from ncsdf.models.grid import GridGeometry
from ncsdf.models.grid_encoding import MultiResGrid, level_resolutions


def test_resolutions_are_a_geometric_progression_between_coarsest_and_finest():
    res = level_resolutions(8, 16, 256)
    assert res[0] == 16 and res[-1] == 256 and len(res) == 8
    ratios = [b / a for a, b in zip(res, res[1:])]
    assert all(1.4 < r < 1.55 for r in ratios)  # 16^(1/7) = 1.486, up to integer rounding


@pytest.mark.parametrize("log2_size", [20, 6])  # dense levels; hashed fine level
def test_interpolation_reproduces_a_linear_field_on_dense_levels(log2_size):
    grid = MultiResGrid(num_levels=2, features_per_level=1, min_resolution=2, max_resolution=4, log2_hashmap_size=log2_size)
    with torch.no_grad():
        start = 0
        for res, size, hashed in zip(grid.resolutions, grid.level_sizes, grid.level_hashed):
            i = torch.arange(size)
            x, y, z = i % (res + 1), (i // (res + 1)) % (res + 1), i // (res + 1) ** 2
            grid.table[start:start + size, 0] = (x + 2 * y + 3 * z).float() / res
            start += size
    x = torch.rand(64, 3) * 2 - 1
    expected = ((x + 1) / 2) @ torch.tensor([1.0, 2.0, 3.0])
    out = grid(x)
    for level, hashed in enumerate(grid.level_hashed):
        if not hashed:
            torch.testing.assert_close(out[:, level], expected, atol=1e-5, rtol=0)
    assert grid.level_hashed == [False, log2_size == 6]


@pytest.mark.parametrize("log2_size", [20, 5])
def test_interpolation_gradcheck_first_and_second_order(log2_size):
    torch.manual_seed(0)
    grid = MultiResGrid(num_levels=2, features_per_level=2, min_resolution=2, max_resolution=3, log2_hashmap_size=log2_size, init_std=1.0).double()
    # Keep points away from cell faces, where the piecewise-trilinear field has kinks.
    x = (torch.rand(6, 3, dtype=torch.float64) * 0.8 + 0.1) / 6.0 * 2 - 1 + torch.tensor([2, 1, 3]) * (2.0 / 6.0)
    x.requires_grad_(True)

    def field(x, table):
        return torch.func.functional_call(grid, {"table": table}, (x,))

    table = grid.table.detach().clone().requires_grad_(True)
    assert torch.autograd.gradcheck(field, (x, table), eps=1e-6, atol=1e-5)
    assert torch.autograd.gradgradcheck(field, (x, table), eps=1e-6, atol=1e-5)


def test_geometric_init_is_the_inside_out_sphere():
    torch.manual_seed(0)
    geo = GridGeometry(min_resolution=4, max_resolution=16, feature_dim=8, hidden_dim=128, radius=0.8)
    with torch.no_grad():
        sdf = geo.sdf(torch.tensor([[0.0, 0.0, 0.0], [0.95, 0.95, 0.95]]))[:, 0]
        r = torch.linspace(0.0, 1.6, 9)
        dirs = torch.nn.functional.normalize(torch.randn(400, 3), dim=-1)
        profile = geo.sdf(dirs * r[:, None, None])[..., 0].mean(1)
    assert sdf[0] > 0.5 and sdf[1] < 0
    assert torch.all(profile[1:] < profile[:-1])
    torch.testing.assert_close(profile, 0.8 - r, atol=0.2, rtol=0)  # ~ radius - |x| on average


def test_shapes_and_trainable_eikonal_gradient():
    geo = GridGeometry(min_resolution=4, max_resolution=16, feature_dim=8, hidden_dim=32)
    x = torch.rand(2, 5, 3) * 2 - 1
    sdf, feat, grad = geo.sdf_and_gradient(x, create_graph=True)
    assert sdf.shape == (2, 5, 1) and feat.shape == (2, 5, 8) and grad.shape == (2, 5, 3)
    ((grad.norm(dim=-1) - 1) ** 2).mean().backward()
    # Geometric init: the grid inputs start silent, so first their decoder weights learn ...
    assert geo.decoder.layers[0].weight.grad[:, 3:].abs().sum() > 0
    with torch.no_grad():
        geo.decoder.layers[0].weight[:, 3:].normal_(0, 0.1)
    _, _, grad = geo.sdf_and_gradient(x, create_graph=True)
    ((grad.norm(dim=-1) - 1) ** 2).mean().backward()
    # ... and then the eikonal loss reaches the grids through the second derivative.
    assert geo.encoding.table.grad.abs().sum() > 0
    names = [g["name"] for g in geo.parameter_groups(1e-3)]
    assert names == ["grid", "decoder"]
    assert geo.parameter_groups(1e-3)[0]["lr"] == pytest.approx(1e-3 * geo.grid_lr_factor)


def test_finite_difference_gradient_matches_autograd_on_a_smooth_field():
    torch.manual_seed(0)
    geo = GridGeometry(min_resolution=8, max_resolution=32, feature_dim=4, hidden_dim=16, gradient="numerical", fd_anneal_fraction=1.0)
    with torch.no_grad():  # a smooth field, sampled on every level: sin of the corner positions
        grid = geo.encoding
        start = 0
        for res, size in zip(grid.resolutions, grid.level_sizes):
            i = torch.arange(size)
            p = torch.stack([i % (res + 1), (i // (res + 1)) % (res + 1), i // (res + 1) ** 2], -1).float() / res * 2 - 1
            grid.table[start:start + size] = torch.sin(1.5 * p @ torch.randn(3, 4))
            start += size
        geo.decoder.layers[0].weight.normal_(0, 0.3)
    geo.set_progress(100, 100)
    assert geo.finite_difference.eps == pytest.approx(grid.cell_sizes()[-1])
    geo.finite_difference.eps = 1e-3  # compare away from the annealing: a small step
    x = torch.rand(256, 3) * 1.6 - 0.8
    _, _, fd = geo.sdf_and_gradient(x, create_graph=False)
    _, _, exact = super(GridGeometry, geo).sdf_and_gradient(x, create_graph=False)
    cos = torch.nn.functional.cosine_similarity(fd, exact, dim=-1)
    assert cos.median() > 0.999
    rel = (fd - exact).norm(dim=-1) / exact.norm(dim=-1).clamp_min(1e-6)
    assert rel.median() < 0.02


def test_finite_difference_step_shrinks_coarse_to_fine_and_trains():
    geo = GridGeometry(min_resolution=4, max_resolution=16, feature_dim=4, hidden_dim=16, gradient="numerical", fd_anneal_fraction=0.5)
    cells = geo.encoding.cell_sizes()
    geo.set_progress(0, 20)
    assert geo.finite_difference.eps == pytest.approx(cells[0])
    geo.set_progress(5, 20)
    assert cells[-1] < geo.finite_difference.eps < cells[0]
    geo.set_progress(50, 20)
    assert geo.finite_difference.eps == pytest.approx(cells[-1])
    with torch.no_grad():
        geo.decoder.layers[0].weight[:, 3:].normal_(0, 0.1)
    sdf, feat, grad = geo.sdf_and_gradient(torch.rand(16, 3) * 2 - 1, create_graph=True)
    ((grad.norm(dim=-1) - 1) ** 2).mean().backward()
    assert geo.encoding.table.grad.abs().sum() > 0
