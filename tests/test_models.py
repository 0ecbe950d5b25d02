import pytest
import torch

from ncsdf.data.analytic import AnalyticRoom, render_analytic_scene
from ncsdf.models.color import ColorNet
from ncsdf.models.density import NeuSDensity as Variance
from ncsdf.models.encoding import FrequencyEncoding
from ncsdf.models.geometry import MLPGeometry


def test_frequency_encoding_values():
    enc = FrequencyEncoding(3, 2)
    x = torch.tensor([[0.5, -1.0, 2.0]])
    out = enc(x)
    assert out.shape == (1, enc.out_dim) == (1, 15)
    assert torch.allclose(out[0, :3], x[0])
    assert torch.allclose(out[0, 3:9], torch.sin(torch.tensor([0.5, -1.0, 2.0, 1.0, -2.0, 4.0])))
    assert torch.allclose(out[0, 9:], torch.cos(torch.tensor([0.5, -1.0, 2.0, 1.0, -2.0, 4.0])))


def test_geometric_init_is_inside_out():
    torch.manual_seed(0)
    geo = MLPGeometry(radius=0.6)
    scene = render_analytic_scene(AnalyticRoom(), num_views=8, width=8, height=6, seed=0)
    cams = torch.from_numpy(scene.c2w[:, :3, 3])
    with torch.no_grad():
        assert (geo.sdf(cams) > 0.1).all(), "SDF must be positive around the cameras"
        # points in the shell just outside the [-1, 1]^3 box (one coordinate pushed past 1)
        pts = torch.rand(4000, 3) * 2 - 1
        axis = torch.randint(0, 3, (4000,))
        pts[torch.arange(4000), axis] = torch.sign(pts[torch.arange(4000), axis]) * (1.0 + 0.5 * torch.rand(4000))
        outside = geo.sdf(pts)
    assert (outside < 0).float().mean() > 0.97 and outside.mean() < -0.2, "SDF must be negative outside the box"
    inner = torch.rand(256, 3) * 0.8 - 0.4
    sdf, _, grad = geo.sdf_and_gradient(inner, create_graph=False)
    assert torch.corrcoef(torch.stack([sdf[:, 0], -inner.norm(dim=-1)]))[0, 1] > 0.7  # a sphere, decreasing outward
    far = inner.norm(dim=-1) > 0.2
    assert ((grad * inner).sum(-1)[far] < 0).float().mean() > 0.9  # gradient points back toward the cameras


def test_geometry_gradient_trains_through_create_graph():
    geo = MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=8, skip_layers=())
    x = torch.rand(16, 3)
    _, feat, grad = geo.sdf_and_gradient(x, create_graph=True)
    assert feat.shape == (16, 8)
    ((grad.norm(dim=-1) - 1) ** 2).mean().backward()
    first = geo.mlp.layers[0].parametrizations.weight.original1
    assert first.grad is not None and first.grad.abs().sum() > 0, "the eikonal loss must reach the first layer" 


def test_color_net_and_variance():
    net = ColorNet(feature_dim=8, hidden_dim=16)
    rgb = net(torch.rand(5, 3), torch.rand(5, 3), torch.rand(5, 3), torch.rand(5, 8))
    assert rgb.shape == (5, 3) and (rgb > 0).all() and (rgb < 1).all()
    var = Variance(init_inv_s=20.0, min_inv_s=5.0)
    assert abs(var().item() - 20.0) < 1e-3
    with torch.no_grad():
        var.log_s.fill_(-10.0)
    assert var().item() == 5.0


def test_variance_floor_rises_on_schedule_and_keeps_learned_values_above_it():
    var = Variance(init_inv_s=20.0, min_inv_s=10.0, final_min_inv_s=110.0, floor_fraction=0.5)
    var.set_progress(0, 200)
    assert abs(var().item() - 20.0) < 1e-3  # learned value above the floor
    var.set_progress(50, 200)
    assert abs(var().item() - 60.0) < 1e-4  # floor (10 -> 110) halfway
    var.set_progress(500, 200)
    assert abs(var().item() - 110.0) < 1e-4
    with torch.no_grad():
        var.log_s.fill_(0.6)  # exp(6) ~ 403 > floor
    assert abs(var().item() - float(torch.exp(torch.tensor(6.0)))) < 1e-2



def test_split_sdf_gives_the_values_and_second_order_gradients_of_slicing(monkeypatch):
    """`split_sdf` (one gradient tensor in backward) against the two slices it replaced: bit-identical SDF,
    features, SDF gradient and parameter gradients of an eikonal + feature loss, for every geometry."""
    from ncsdf.models import grid, hybrid, mlp

    torch.manual_seed(0)
    joint_grid = grid.GridGeometry(min_resolution=4, max_resolution=16, feature_dim=8, hidden_dim=32)
    joint_grid.decoder.joint_output = True
    models = [MLPGeometry(num_layers=3, hidden_dim=32, feature_dim=8, skip_layers=(), joint_output=True),
              joint_grid,
              hybrid.HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8)]
    x = torch.rand(512, 3) * 1.6 - 0.8
    for model in models:
        with torch.no_grad():
            for p in model.parameters():
                p.add_(0.05 * torch.randn_like(p))
    split = [_eikonal_and_feature_loss_outputs(model, x) for model in models]
    for module in (mlp, hybrid):
        monkeypatch.setattr(module, "split_sdf", lambda out: (out[..., :1], out[..., 1:]))
    sliced = [_eikonal_and_feature_loss_outputs(model, x) for model in models]
    for model, a, b in zip(models, split, sliced):
        assert len(a) == len(b) > 3
        assert all(torch.equal(u, v) for u, v in zip(a, b)), type(model).__name__


def _eikonal_and_feature_loss_outputs(model, x):
    """SDF, features, SDF gradient and every parameter's gradient of an eikonal + feature + SDF loss."""
    sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
    loss = ((grad.norm(dim=-1) - 1) ** 2).mean() + feature.square().mean() + sdf.abs().mean()
    params = torch.autograd.grad(loss, list(model.parameters()), allow_unused=True)
    return [sdf.detach(), feature.detach(), grad.detach()] + [p for p in params if p is not None]


def test_separate_sdf_head_gives_the_joint_heads_values_and_second_order_gradients():
    """The separate output rows (the SDF row and the feature rows as two products) against the joint output layer
    (`joint_output=True`, one product): the same SDF, features, SDF gradient and parameter gradients of an eikonal
    loss to fp32 rounding, for the MLP geometry (weight-normed, with a skip) and the grid geometry, in fp32 and under
    bf16 hidden layers (fp32 feature rows: the policy's `mixed_features` is tested in tests/test_mixed_precision.py);
    and `sdf()` (up-sampling, mesh export), which skips the feature rows, gives forward's SDF."""
    from ncsdf.compute import ComputePolicy
    from ncsdf.models.grid import GridGeometry

    def joined(model, joint: bool, precision: str):
        sdf_mlp = model.mlp if isinstance(model, MLPGeometry) else model.decoder
        sdf_mlp.joint_output = joint
        return ComputePolicy(hidden_precision=precision).apply(model)

    x = torch.rand(700, 3) * 1.6 - 0.8  # not a multiple of the bf16 row bucket
    builds = [
        lambda joint, precision: joined(MLPGeometry(num_layers=4, hidden_dim=48, feature_dim=16, skip_layers=(2,)),
                                        joint, precision),
        lambda joint, precision: joined(GridGeometry(min_resolution=4, max_resolution=16, feature_dim=16, hidden_dim=32),
                                        joint, precision),
    ]
    for build in builds:
        for precision, tol in (("fp32", 1e-5), ("bf16", 1e-5)):
            torch.manual_seed(0)
            joint = build(True, precision)
            with torch.no_grad():
                for p in joint.parameters():
                    p.add_(0.05 * torch.randn_like(p))
            separate = build(False, precision)
            separate.load_state_dict(joint.state_dict())
            a = _eikonal_and_feature_loss_outputs(joint, x)
            b = _eikonal_and_feature_loss_outputs(separate, x)
            name = f"{type(joint).__name__} {precision}"
            assert len(a) == len(b) == 3 + len(list(joint.parameters())), name
            for i, (u, v) in enumerate(zip(a, b)):
                scale = u.abs().max().clamp_min(1e-6)
                assert u.shape == v.shape and ((u - v).abs().max() / scale) < tol, (name, i, (u - v).abs().max(), scale)
            assert any(p.abs().max() > 0 for p in a[3:]), name
            with torch.no_grad():
                assert torch.equal(separate.sdf(x), separate(x)[0]), name
                assert torch.allclose(joint.sdf(x), separate.sdf(x), rtol=0, atol=1e-6 * a[0].abs().max()), name


def test_the_hybrids_branch_keeps_the_joint_output_and_the_other_geometries_separate_rows():
    from ncsdf.models.grid import GridGeometry
    from ncsdf.models.hybrid import HybridGeometry

    hybrid = HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8)
    assert hybrid.smooth.mlp.joint_output  # the decoder reads F_smooth: the SDF gradient needs every row
    assert not MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=4, skip_layers=()).mlp.joint_output
    assert not GridGeometry(min_resolution=4, max_resolution=8, feature_dim=4, hidden_dim=16).decoder.joint_output
