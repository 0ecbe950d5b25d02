"""The up-sampling's SDF cache (ncsdf/render/sdf_cache.py): values, refresh schedule, samples, probes, training and validation."""

from __future__ import annotations

import pytest
import torch
from hydra.errors import InstantiationException
from hydra.utils import instantiate

from ncsdf.render.rays import near_far_from_box
from ncsdf.render.sdf_cache import UpsamplingSDFCache
from ncsdf.render.volume import SamplingConfig, coarse_z, hierarchical_z
from tests.conftest import compose_config


def plane(p: torch.Tensor) -> torch.Tensor:
    return (p @ torch.tensor([0.3, -0.5, 0.8]) - 0.1)[..., None]


def sphere(p: torch.Tensor) -> torch.Tensor:
    return p.norm(dim=-1, keepdim=True) - 0.5


def room(p: torch.Tensor) -> torch.Tensor:
    """A room-like inside-out sphere: free space (SDF > 0) inside."""
    return -sphere(p)


def _room_rays(n: int = 256):
    """Rays from inside `room`, and the depth where each meets its wall (once)."""
    torch.manual_seed(0)
    rays_o = torch.rand(n, 3) * 0.4 - 0.2
    rays_d = torch.nn.functional.normalize(torch.randn(n, 3), dim=-1)
    b = (rays_o * rays_d).sum(-1)
    crossing = -b + (b**2 - rays_o.norm(dim=-1) ** 2 + 0.25).sqrt()
    return rays_o, rays_d, crossing


def test_an_affine_sdf_is_read_back_exactly_and_a_sphere_within_the_interpolation_error():
    torch.manual_seed(0)
    points = torch.rand(4096, 3) * 2 - 1
    cache = UpsamplingSDFCache(resolution=17)
    cache.update(0, plane)
    torch.testing.assert_close(cache(points), plane(points), atol=1e-5, rtol=0)  # trilinear is exact on planes

    cache = UpsamplingSDFCache(resolution=48)
    cache.update(0, sphere)
    h = 2.0 / 47
    near_surface = points[(sphere(points)[:, 0].abs() < 0.1)]
    error = (cache(near_surface) - sphere(near_surface)).abs().max()
    assert error < h**2 / 0.4 * 3 / 8 + 1e-6  # trilinear error bound: (h^2 / 8) * sum of curvatures (3 / r)
    assert error > 0  # curved: not read back exactly


def test_points_outside_the_box_read_its_border_and_keep_their_shape():
    cache = UpsamplingSDFCache(resolution=9)
    cache.update(0, plane)
    outside = torch.tensor([[[3.0, 0.2, -0.4]], [[0.1, -7.0, 0.9]]])
    assert cache(outside).shape == (2, 1, 1)
    torch.testing.assert_close(cache(outside), plane(outside.clamp(-1, 1)), atol=1e-5, rtol=0)


def test_the_grid_is_refreshed_every_refresh_every_steps_and_when_a_fit_starts_or_resumes():
    calls = []

    def counted(p):
        calls.append(p.shape[0])
        return sphere(p)

    cache = UpsamplingSDFCache(resolution=10, refresh_every=5, chunk=300)
    refreshed = [step for step in [0, 1, 4, 5, 5, 6, 9, 10, 12, 0, 3] if cache.update(step, counted)]
    assert refreshed == [0, 5, 10, 0]  # step 5 twice (two batches of one step): one refresh
    assert sum(calls) == 4 * 1000 and max(calls) == 300  # every vertex, in chunks
    resumed = UpsamplingSDFCache(resolution=10, refresh_every=5)
    assert [step for step in range(12, 21) if resumed.update(step, sphere)] == [12, 15, 20]  # empty, then on schedule


def test_reading_before_the_first_refresh_and_bad_settings_raise():
    with pytest.raises(RuntimeError, match="before its first refresh"):
        UpsamplingSDFCache(resolution=8)(torch.zeros(1, 3))
    with pytest.raises(ValueError, match="resolution must be >= 2"):
        UpsamplingSDFCache(resolution=1)


def test_samples_placed_from_the_cache_are_those_placed_from_the_network():
    rays_o, rays_d, crossing = _room_rays()
    near, far = near_far_from_box(rays_o, rays_d)
    cfg = SamplingConfig(n_samples=16, n_importance=8, up_sample_steps=2)
    z0 = coarse_z(near, far, 16, False)
    exact = hierarchical_z(room, rays_o, rays_d, z0, cfg)
    differences = []
    for resolution in (48, 96):
        cache = UpsamplingSDFCache(resolution=resolution)
        cache.update(0, room)
        cached = hierarchical_z(cache, rays_o, rays_d, z0, cfg)
        for z in (exact, cached):  # 7 of the 24 samples within 5 cm of the wall on every ray (coarse: 1.3 on average)
            assert ((z - crossing[:, None]).abs() < 0.05).sum(-1).min() >= 7
        differences.append((cached - exact).abs().max())
    assert differences[0] < 0.01 and differences[1] < differences[0] / 3  # second order in the cell size


def test_training_and_validation_read_the_cache_and_the_network_only_at_the_rendered_samples():
    cfg = compose_config(["dataset=analytic/tiny", "geometry=hybrid", "sampler=random", "nc=off", "size=tiny",
                          "schedule=smoke", "upsampling=cached", "upsampling.resolution=12"])
    system = instantiate(cfg.system)
    assert isinstance(system.upsampling_cache, UpsamplingSDFCache)
    points_read = []
    network_sdf = system.geometry.sdf
    system.geometry.sdf = lambda x: (points_read.append(x[..., 0].numel()), network_sdf(x))[1]
    system.upsampling_cache.update(0, system.geometry.sdf)
    assert points_read == [12**3]
    rays_o = torch.zeros(64, 3)
    rays_d = torch.nn.functional.normalize(torch.randn(64, 3), dim=-1)
    points_read.clear()
    system.render(rays_o, rays_d, training=True)
    assert points_read == []  # the up-sampling read the cache; the rendered samples go through forward()
    system.render(rays_o, rays_d, training=False)
    assert points_read == []  # validation's up-sampling reads the cache as well
    system.upsampling_cache = None  # upsampling=network: the coarse pass and each round but the last
    system.render(rays_o, rays_d, training=False)
    sampling = system.sampling
    assert points_read == [64 * sampling.n_samples, 64 * sampling.n_importance // sampling.up_sample_steps]


def test_the_default_reads_the_cache_and_network_or_exact_the_network():
    base = ["dataset=analytic/tiny", "geometry=mlp", "sampler=random", "nc=off", "size=tiny", "schedule=smoke"]
    system = instantiate(compose_config(base).system)
    assert isinstance(system.upsampling_cache, UpsamplingSDFCache) and not system.upsampling_cache.filled
    system.render(torch.zeros(8, 3), torch.nn.functional.normalize(torch.randn(8, 3), dim=-1), training=True)
    assert system.upsampling_cache.filled and system.upsampling_cache.refreshed_at == 0  # filled on first use
    for override in ("upsampling=network", "compute=exact"):
        cfg = compose_config(base + [override])
        assert cfg.upsampling is None and instantiate(cfg.system).upsampling_cache is None


def test_a_probe_at_the_coarse_samples_is_the_plain_up_sampling_and_a_probe_adds_only_importance_samples():
    rays_o, rays_d, _ = _room_rays()
    near, far = near_far_from_box(rays_o, rays_d)
    cfg = SamplingConfig(n_samples=12, n_importance=8, up_sample_steps=2)
    z0 = coarse_z(near, far, 12, True)
    plain = hierarchical_z(room, rays_o, rays_d, z0, cfg)
    assert torch.equal(hierarchical_z(room, rays_o, rays_d, z0, cfg, probe_z=z0), plain)
    probed = hierarchical_z(room, rays_o, rays_d, z0, cfg, probe_z=coarse_z(near, far, 64, True))
    assert probed.shape == (256, 20) and bool((probed[:, 1:] >= probed[:, :-1]).all())  # sorted, 12 + 8 per ray
    assert all(bool(torch.isin(z0[r], probed[r]).all()) for r in range(256))  # every coarse sample is rendered


def test_a_dense_probe_of_the_cache_places_the_importance_samples_nearer_the_surface():
    rays_o, rays_d, crossing = _room_rays()
    near, far = near_far_from_box(rays_o, rays_d)
    cfg = SamplingConfig(n_samples=8, n_importance=8, up_sample_steps=2)
    cache = UpsamplingSDFCache(resolution=40)
    cache.update(0, room)
    z0 = coarse_z(near, far, 8, False)
    sparse = hierarchical_z(cache, rays_o, rays_d, z0, cfg)
    dense = hierarchical_z(cache, rays_o, rays_d, z0, cfg, probe_z=coarse_z(near, far, 64, False))

    def mean_importance_distance(z):  # the 8 samples nearest the wall on each ray
        return (z - crossing[:, None]).abs().sort(dim=-1).values[:, :8].mean()

    assert mean_importance_distance(dense) < 0.6 * mean_importance_distance(sparse)  # measured: 0.0155 against 0.0307


def test_training_and_validation_probe_the_cache_at_up_sample_probes_depths_and_render_coarse_plus_importance():
    cfg = compose_config(["dataset=analytic/tiny", "geometry=mlp", "sampler=random", "nc=off", "size=tiny",
                          "schedule=smoke", "upsampling.resolution=12", "schedule.up_sample_probes=48"])
    system = instantiate(cfg.system)
    system.upsampling_cache.update(0, system.geometry.sdf)
    reads = []
    cache_forward = system.upsampling_cache.forward
    system.upsampling_cache.forward = lambda x: (reads.append(x.shape[:-1]), cache_forward(x))[1]
    rays_o = torch.zeros(32, 3)
    rays_d = torch.nn.functional.normalize(torch.randn(32, 3), dim=-1)
    out = system.render(rays_o, rays_d, training=True)
    s = system.sampling
    assert reads[0] == (32, 48) and len(reads) == s.up_sample_steps  # the probe, then each round's new samples but the last
    assert out["sdf"].shape == (32, s.n_samples + s.n_importance)
    reads.clear()
    system.render(rays_o, rays_d, training=False)
    assert reads[0] == (32, 48) and len(reads) == s.up_sample_steps  # validation probes the cache the same way
    with pytest.raises(InstantiationException, match="up_sample_probes must be >= 0"):
        instantiate(compose_config(["dataset=analytic/tiny", "geometry=mlp", "sampler=random", "nc=off", "size=tiny",
                                    "schedule=smoke", "schedule.up_sample_probes=-1"]).system)


def test_a_state_dict_without_the_grid_loads_into_an_empty_cache():
    """Runs saved before the grid was part of checkpoints still load (ncsdf-analyze, load_run): the cache is empty
    and refills on first use; a state dict with the grid restores it and its refresh step."""
    sphere = lambda p: 0.5 - p.norm(dim=-1, keepdim=True)
    filled = UpsamplingSDFCache(resolution=8, refresh_every=5)
    filled.update(3, sphere)
    older = {k: v for k, v in filled.state_dict().items() if k not in ("values", "refresh_step")}
    empty = UpsamplingSDFCache(resolution=8, refresh_every=5)
    empty.load_state_dict(older)  # strict: no missing-key error
    assert not empty.filled
    restored = UpsamplingSDFCache(resolution=8, refresh_every=5)
    restored.load_state_dict(filled.state_dict())
    assert restored.filled and restored.refreshed_at == 3 and torch.equal(restored.values, filled.values)
