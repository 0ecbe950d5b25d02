"""grid_interpolation=fused (the grids' trilinear interpolation with its own derivatives in fused kernels) against
autograd on the plain expression: the same features, SDF gradient (first derivative), eikonal parameter
gradients (second derivative) and, for a plain backward, the points' second derivative; compiled kernels
against the same formulas eager; derivatives for the points only when something uses them."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from hydra.utils import instantiate

import ncsdf.models.grid_interpolation as gi
from ncsdf.models.grid_encoding import MultiResGrid, corner_weights
from tests.conftest import compose_config


def plain_interpolate(table: torch.Tensor, frac: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """The autograd path's expression: gathered corners weighted by `corner_weights`."""
    w = corner_weights(torch.stack([1.0 - frac, frac], dim=-1))
    return (w[:, :, None] * table[rows]).sum(1)


def random_cells(m: int, rows_in_table: int, channels: int, dtype=torch.float64):
    torch.manual_seed(0)
    table = torch.randn(rows_in_table, channels, dtype=dtype, requires_grad=True)
    frac = torch.rand(m, 3, dtype=dtype, requires_grad=True)
    rows = torch.randint(0, rows_in_table, (m, 8))
    rows[0] = rows[1]  # two cells sharing corners: the scatter-adds must add them up
    return table, frac, rows


def test_values_first_and_second_derivatives_equal_autograds_in_float64():
    """The formulas, eager (the compiled kernels are checked against them below, and on a grid in fp64)."""
    table, frac, rows = random_cells(9, 20, 3)
    fused = lambda t, f: gi.interpolate(t, f, rows, gi.EAGER)
    torch.testing.assert_close(fused(table, frac), plain_interpolate(table, frac, rows), rtol=1e-12, atol=1e-12)
    assert torch.autograd.gradcheck(fused, (table, frac))
    assert torch.autograd.gradgradcheck(fused, (table, frac))


def test_compiled_kernels_compute_the_eager_formulas_and_scatter_as_scatter_add():
    """Each compiled kernel against its eager formula (fp32); the scatter-adds bit-identical to torch's
    `scatter_add_` of the same products and to themselves from call to call (one thread: no atomic adds)."""
    table, frac, rows = random_cells(5000, 700, 4, torch.float32)
    table, frac = table.detach(), frac.detach()
    g, gg = torch.randn(5000, 4), torch.randn(5000, 3)
    args = {"value": (table, rows, frac), "frac_gradient": (table, rows, frac, g),
            "table_gradient": (rows, frac, g, 700), "directional_value": (table, rows, frac, gg),
            "directional_table_gradient": (rows, frac, gg, g, 700), "frac_hessian": (table, rows, frac, gg, g)}
    for name, a in args.items():
        eager, compiled = gi.EAGER[name](*a), gi.COMPILED[name](*a)
        torch.testing.assert_close(compiled, eager, rtol=1e-5, atol=1e-5 * float(eager.abs().max()), msg=name)
    w = corner_weights(torch.stack([1.0 - frac, frac], dim=-1))
    products = (w[:, :, None] * g[:, None, :]).reshape(-1, 4)
    reference = torch.zeros(700, 4).scatter_add_(0, rows.reshape(-1, 1).expand(-1, 4), products)
    first = gi.COMPILED["table_gradient"](rows, frac, g, 700)
    assert torch.equal(first, reference)
    assert torch.equal(gi.COMPILED["table_gradient"](rows, frac, g, 700), first)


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
    fused = MultiResGrid(4, 2, 4, 24, 10, init_std=0.5, interpolation="fused").to(dtype)
    fused.load_state_dict(plain.state_dict())
    assert plain.level_hashed[-1] and not plain.level_hashed[0]
    x0 = torch.rand(300, 3, dtype=dtype) * 2.2 - 1.1  # some outside the bound: clamped
    head = torch.randn(plain.out_dim, 1, dtype=dtype)
    a, b = eikonal_backward(plain, x0, head, prune), eikonal_backward(fused, x0, head, prune)
    for name, u, v in zip(["features", "sdf gradient", "table gradient"], a[:3], b[:3]):
        torch.testing.assert_close(v, u, rtol=tol, atol=tol * float(u.abs().max()), msg=lambda m, n=name: f"{n}: {m}")
    assert float(a[2].abs().max()) > 1.0  # the table did receive gradients
    if prune:
        assert a[3] is None and b[3] is None
    else:  # the second derivative w.r.t. the points (the weights' mixed partials)
        torch.testing.assert_close(b[3], a[3], rtol=tol, atol=tol * float(a[3].abs().max()))


def test_derivatives_nothing_uses_are_not_computed():
    """The SDF gradient's backward computes no table gradient, and the loss's backward into the parameters only
    takes neither the points' derivatives nor the weights' mixed partials; a plain backward takes them."""
    calls: list[str] = []

    class Counting(dict):
        def __getitem__(self, name):
            calls.append(name)
            return super().__getitem__(name)

    kernels = Counting(gi._SOURCES)
    table, frac0, rows = random_cells(50, 30, 2)
    head = torch.randn(2, dtype=torch.float64)
    for prune in (True, False):
        calls.clear()
        frac = frac0.detach().clone().requires_grad_(True)
        feat = gi.interpolate(table, frac, rows, kernels)
        (d_frac,) = torch.autograd.grad(torch.tanh(feat @ head).sum(), frac, create_graph=True)
        assert calls == ["value", "frac_gradient"]
        loss = (d_frac**2).sum() + (feat**2).sum()
        loss.backward(inputs=[table]) if prune else loss.backward()
        later = sorted(calls[2:])
        if prune:
            assert later == ["directional_table_gradient", "directional_value", "table_gradient"]
        else:
            assert later == ["directional_table_gradient", "directional_value", "frac_gradient", "frac_hessian",
                             "table_gradient"]


def test_without_gradients_the_value_kernel_alone():
    torch.manual_seed(0)
    plain = MultiResGrid(3, 2, 4, 16, 10, init_std=0.5)
    fused = MultiResGrid(3, 2, 4, 16, 10, init_std=0.5, interpolation="fused")
    fused.load_state_dict(plain.state_dict())
    x = torch.rand(2, 40, 3) * 2 - 1
    with torch.no_grad():
        out = fused(x)
    assert out.grad_fn is None and out.shape == (2, 40, plain.out_dim)
    torch.testing.assert_close(out, plain(x).detach(), rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("geometry", ["grid", "hybrid"])
def test_the_switch_reaches_the_geometrys_grid(geometry):
    def grid_of(model):
        return model.encoding if geometry == "grid" else model.grid

    cfg = compose_config([f"geometry={geometry}", "grid_interpolation=autograd", "size=tiny"])
    assert grid_of(instantiate(cfg.geometry)).interpolation == "autograd"
    cfg = compose_config([f"geometry={geometry}", "grid_interpolation=fused", "size=tiny"])
    assert grid_of(instantiate(cfg.geometry)).interpolation == "fused"
    default = compose_config([f"geometry={geometry}", "size=tiny"])
    assert grid_of(instantiate(default.geometry)).interpolation == "autograd"  # the default
    with pytest.raises(ValueError, match="grid_interpolation must be one of"):
        MultiResGrid(2, 2, 4, 8, 10, interpolation="fast")


def test_a_training_step_equals_the_autograd_paths():
    """The default system (hybrid, normal compensation in stage 2) at tiny widths: the same losses and parameter
    gradients with the fused interpolation as with autograd."""
    cfg = compose_config(["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "grid_interpolation=autograd"])
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    torch.manual_seed(0)
    plain = instantiate(cfg.system)
    plain.set_stage(2)
    fused = copy.deepcopy(plain)
    fused.geometry.grid.interpolation = "fused"
    batch = dm.training_batch(5, 10)
    results = []
    for system in (plain, fused):
        torch.manual_seed(1)  # the same stratified jitter
        losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
        system.backward(losses["total"])
        results.append((losses, {n: p.grad.clone() for n, p in system.named_parameters() if p.grad is not None}))
    (loss_a, grads_a), (loss_b, grads_b) = results
    torch.testing.assert_close(loss_b["total"], loss_a["total"], rtol=1e-6, atol=0)
    assert grads_a.keys() == grads_b.keys() and "geometry.grid.table" in grads_a
    for name, ga in grads_a.items():
        torch.testing.assert_close(grads_b[name], ga, rtol=1e-4, atol=1e-5 * float(ga.abs().max()), msg=name)


def test_a_failed_compile_is_one_clear_error(monkeypatch):
    def broken_compile(fn, dynamic, options):
        def run(*args):
            raise OSError("cc1plus: not found\n(long compiler log)")
        return run

    monkeypatch.setattr(torch, "compile", broken_compile)
    table, frac, rows = random_cells(4, 10, 2)
    with pytest.raises(RuntimeError, match=r"could not build its 'value' kernel \(OSError: cc1plus: not found\)"
                                           r".*grid_interpolation=autograd"):
        gi.interpolate(table, frac, rows, gi.kernel_set(compiled=True))


def test_a_fused_hybrid_fit_lowers_loss_and_writes_a_scored_mesh(tmp_path):
    """Through the real entry path: training (double backward through the kernels), validation and mesh export
    (the value kernel without gradients) and the evaluation."""
    from ncsdf.train import run
    from tests.test_end_to_end import read_losses

    run_dir = tmp_path / "run"
    cfg = compose_config(["dataset=analytic/tiny", "geometry=hybrid", "sampler=random", "nc=off", "size=tiny",
                          "schedule=smoke", "trainer.enable_progress_bar=false", "logger=csv", f"run_dir={run_dir}",
                          "grid_interpolation=fused", "schedule.max_steps=150", "schedule.val_every=150",
                          "schedule.mesh_resolution=48", "system.lr=3e-3"])
    run(cfg)
    losses = read_losses(run_dir)
    assert np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3])
    assert (run_dir / "mesh.ply").is_file() and (run_dir / "metrics.json").is_file()
    assert "grid_interpolation: fused" in (run_dir / "config_resolved.yaml").read_text()
