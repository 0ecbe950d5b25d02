"""HybridGeometry: shapes, trainable gradients, initial SDF = the MLP branch's inside-out sphere."""

from __future__ import annotations

import pytest
import torch

from ncsdf.models.hybrid import HybridGeometry


def small_hybrid(**kw) -> HybridGeometry:
    torch.manual_seed(0)
    args = dict(hidden_dim=128, smooth_dim=16, min_resolution=4, max_resolution=16, log2_hashmap_size=10, decoder_hidden_dim=32, feature_dim=24)
    args.update(kw)
    return HybridGeometry(**args)


def test_output_shapes_and_feature_dim():
    geo = small_hybrid()
    x = torch.rand(3, 7, 3) * 2 - 1
    sdf, feat = geo(x)
    assert sdf.shape == (3, 7, 1) and feat.shape == (3, 7, 24) and geo.feature_dim == 24
    s_smooth, f_smooth, f_grid = geo.branches(x)
    assert f_smooth.shape[-1] == 16 and f_grid.shape[-1] == 8 * 4  # paper 4.1: 8 levels x 4 channels
    sdf, feat, grad = geo.sdf_and_gradient(x.reshape(-1, 3), create_graph=False)
    assert grad.shape == (21, 3) and not grad.requires_grad


def test_initial_sdf_is_the_mlp_branch_inside_out_sphere():
    geo = small_hybrid()
    x = torch.cat([torch.rand(64, 3) * 2 - 1, torch.zeros(1, 3), torch.full((1, 3), 0.97)])
    with torch.no_grad():
        sdf, _ = geo(x)
        s_smooth, _, _ = geo.branches(x)
    torch.testing.assert_close(sdf, s_smooth, atol=0, rtol=0)
    assert sdf[-2, 0] > 0.3  # positive at the centre, around the cameras
    assert sdf[-1, 0] < 0  # negative near the corners of the [-1, 1]^3 box


def test_gradients_are_trainable_through_both_branches():
    geo = small_hybrid()
    x = torch.rand(128, 3) * 2 - 1
    sdf, feat, grad = geo.sdf_and_gradient(x, create_graph=True)
    loss = ((grad.norm(dim=-1) - 1) ** 2).mean() + feat.pow(2).mean()
    loss.backward()
    assert geo.grid.table.grad.abs().sum() > 0  # via F_g (colour net input) from the start
    assert geo.decoder[-1].weight.grad[0].abs().sum() > 0  # the zero-initialised SDF row learns
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in geo.smooth.parameters())
    # autograd gradient agrees with finite differences of the SDF
    with torch.no_grad():
        geo.decoder[-1].weight[0].normal_(0, 0.1)
        pts = torch.rand(16, 3) * 1.6 - 0.8
        eps = 1e-3
        fd = torch.stack([(geo.sdf(pts + eps * e) - geo.sdf(pts - eps * e))[:, 0] / (2 * eps) for e in torch.eye(3)], -1)
    _, _, exact = geo.sdf_and_gradient(pts, create_graph=False)
    assert torch.nn.functional.cosine_similarity(fd, exact, dim=-1).min() > 0.99


def test_parameter_groups_give_the_grids_their_own_learning_rate():
    geo = small_hybrid(grid_lr_factor=20.0)
    groups = {g["name"]: g for g in geo.parameter_groups(1e-3)}
    assert set(groups) == {"grid", "mlp", "decoder"}
    assert groups["grid"]["lr"] == pytest.approx(2e-2) and groups["mlp"]["lr"] == pytest.approx(1e-3)
    n = sum(p.numel() for g in groups.values() for p in g["params"])
    assert n == sum(p.numel() for p in geo.parameters())
