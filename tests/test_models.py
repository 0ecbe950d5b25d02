import torch

from ncsdf.data.analytic import AnalyticRoom, render_analytic_scene
from ncsdf.models.color import ColorNet
from ncsdf.models.encoding import FrequencyEncoding
from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.density import NeuSDensity as Variance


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
    from ncsdf.models import geometry as geometry_module
    from ncsdf.models import grid, hybrid

    def eikonal_outputs(model, x):
        sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
        loss = ((grad.norm(dim=-1) - 1) ** 2).mean() + feature.square().mean() + sdf.abs().mean()
        params = torch.autograd.grad(loss, list(model.parameters()), allow_unused=True)
        return [sdf.detach(), feature.detach(), grad.detach()] + [p for p in params if p is not None]

    torch.manual_seed(0)
    models = [MLPGeometry(num_layers=3, hidden_dim=32, feature_dim=8, skip_layers=()),
              grid.GridGeometry(min_resolution=4, max_resolution=16, feature_dim=8, hidden_dim=32),
              hybrid.HybridGeometry(hidden_dim=32, smooth_dim=8, max_resolution=16, decoder_hidden_dim=16, feature_dim=8)]
    x = torch.rand(512, 3) * 1.6 - 0.8
    for model in models:
        with torch.no_grad():
            for p in model.parameters():
                p.add_(0.05 * torch.randn_like(p))
    split = [eikonal_outputs(model, x) for model in models]
    for module in (geometry_module, grid, hybrid):
        monkeypatch.setattr(module, "split_sdf", lambda out: (out[..., :1], out[..., 1:]))
    sliced = [eikonal_outputs(model, x) for model in models]
    for model, a, b in zip(models, split, sliced):
        assert len(a) == len(b) > 3
        assert all(torch.equal(u, v) for u, v in zip(a, b)), type(model).__name__
