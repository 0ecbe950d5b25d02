import math

import torch

from ncsdf.render.neus import composite, compositing_weights, neus_alpha, sample_pdf, upsample_weights
from ncsdf.render.volume import SamplingConfig, coarse_z, hierarchical_z


def test_alpha_and_weights_match_a_per_sample_loop():
    torch.manual_seed(0)
    sdf = torch.sort(torch.rand(4, 12) * 2 - 1, dim=-1, descending=True).values
    sdf[1] = torch.rand(12) - 0.5  # unsorted row: alpha clipped at 0 where the SDF rises
    inv_s = 7.5
    alpha = neus_alpha(sdf[:, :-1], sdf[:, 1:], inv_s)
    weights = compositing_weights(alpha)
    phi = lambda x: 1.0 / (1.0 + math.exp(-inv_s * x))
    for r in range(sdf.shape[0]):
        transmittance = 1.0
        for i in range(sdf.shape[1] - 1):
            a = max((phi(sdf[r, i]) - phi(sdf[r, i + 1])) / phi(sdf[r, i]), 0.0)
            assert math.isclose(alpha[r, i].item(), a, abs_tol=1e-4)
            assert math.isclose(weights[r, i].item(), transmittance * a, abs_tol=1e-4)
            transmittance *= 1.0 - a


def test_weights_sum_at_most_one_and_composite():
    torch.manual_seed(1)
    alpha = torch.rand(100, 32)
    w = compositing_weights(alpha)
    assert (w >= 0).all() and (w.sum(-1) <= 1.0 + 1e-5).all()
    values = torch.rand(100, 32, 3)
    assert torch.allclose(composite(w, values), (w[..., None] * values).sum(1))


def test_opaque_surface_gets_all_weight_at_the_crossing():
    z = torch.linspace(0.0, 2.0, 201)[None]
    sdf = 1.0 - z  # plane at depth 1, positive in front
    w = compositing_weights(neus_alpha(sdf[:, :-1], sdf[:, 1:], 2000.0))
    assert math.isclose(w.sum().item(), 1.0, abs_tol=1e-3)
    mid = 0.5 * (z[:, :-1] + z[:, 1:])
    assert math.isclose((w * mid).sum().item(), 1.0, abs_tol=0.01)


def test_sample_pdf_puts_samples_in_the_heavy_bin():
    bins = torch.linspace(0, 1, 11)[None]
    weights = torch.zeros(1, 10)
    weights[0, 7] = 1.0
    s = sample_pdf(bins, weights, 64, deterministic=True)
    assert ((s >= 0.7) & (s <= 0.8)).float().mean() > 0.95


def test_hierarchical_samples_cluster_at_the_zero_crossing():
    rays_o = torch.zeros(8, 3)
    rays_d = torch.tensor([[1.0, 0.0, 0.0]]).repeat(8, 1)
    near, far = torch.zeros(8, 1), torch.full((8, 1), 2.0)
    cfg = SamplingConfig(n_samples=16, n_importance=32, up_sample_steps=4)
    z = hierarchical_z(lambda p: 0.73 - p[..., :1], rays_o, rays_d, coarse_z(near, far, 16, False), cfg)
    assert z.shape == (8, 48)
    assert (z[:, 1:] >= z[:, :-1]).all()
    assert ((z - 0.73).abs() < 0.1).sum(-1).min() >= 24


def _hierarchical_z_every_round(sdf_fn, rays_o, rays_d, z, cfg):
    """The plain loop that also evaluates the last round's samples (whose SDF no round reads)."""
    per_step = cfg.n_importance // cfg.up_sample_steps
    sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * z[..., None])[..., 0]
    for i in range(cfg.up_sample_steps):
        weights = upsample_weights(z, sdf, cfg.base_inv_s * 2**i)
        new_z = sample_pdf(z, weights, per_step, deterministic=True)
        new_sdf = sdf_fn(rays_o[:, None, :] + rays_d[:, None, :] * new_z[..., None])[..., 0]
        z, order = torch.sort(torch.cat([z, new_z], dim=-1), dim=-1)
        sdf = torch.gather(torch.cat([sdf, new_sdf], dim=-1), -1, order)
    return z


def test_hierarchical_z_skips_only_the_unread_last_evaluation():
    torch.manual_seed(0)
    rays_o = torch.rand(32, 3) * 0.2
    rays_d = torch.nn.functional.normalize(torch.randn(32, 3), dim=-1)
    near, far = torch.zeros(32, 1), torch.full((32, 1), 1.5)

    def sphere(p):  # a sphere of radius 0.5 at the origin, its points counted
        evaluated.append(p[..., 0].numel())
        return p.norm(dim=-1, keepdim=True) - 0.5

    for steps, n_importance in [(1, 8), (2, 8), (4, 32)]:
        cfg = SamplingConfig(n_samples=16, n_importance=n_importance, up_sample_steps=steps)
        z0 = coarse_z(near, far, 16, False)
        evaluated = []
        plain = _hierarchical_z_every_round(sphere, rays_o, rays_d, z0, cfg)
        plain_points = sum(evaluated)
        evaluated = []
        fast = hierarchical_z(sphere, rays_o, rays_d, z0, cfg)
        assert torch.equal(fast, plain)
        assert plain_points - sum(evaluated) == 32 * n_importance // steps
        assert len(evaluated) == steps  # the coarse pass and every round but the last
