"""Normal compensation: rotation order, identity at zero, and learning a known view-dependent bias."""

from __future__ import annotations

import math
from pathlib import Path


import numpy as np
import pytest
import torch
from lightning.fabric.utilities.data import AttributeDict
from scipy.spatial.transform import Rotation

from ncsdf.models.compensation import NormalCompensation, rotate_zyx, rotation_x, rotation_y, rotation_z
from ncsdf.render.neus import composite
from ncsdf.systems.losses import normal_loss, normal_loss_per_ray
from ncsdf.systems.ncsdf import NCSDFSystem


def test_rotation_matches_an_independent_construction():
    rng = np.random.default_rng(0)
    angles = rng.uniform(-1.0, 1.0, size=(64, 3))
    normals = rng.normal(size=(64, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # Extrinsic x, then y, then z == Rz @ Ry @ Rx (scipy lower-case 'xyz' is extrinsic).
    expected = Rotation.from_euler("xyz", angles).apply(normals)
    got = rotate_zyx(torch.from_numpy(normals), torch.from_numpy(angles)).numpy()
    assert np.allclose(got, expected, atol=1e-10)


def test_single_axis_rotations_and_order():
    a = torch.tensor(math.pi / 2, dtype=torch.float64)
    x, y, z = torch.eye(3, dtype=torch.float64)
    assert torch.allclose(rotation_x(a) @ y, z)
    assert torch.allclose(rotation_y(a) @ z, x)
    assert torch.allclose(rotation_z(a) @ x, y)
    # x first then z: y -> z (about x) -> z (about z); the other order would give y -> -x -> -x.
    out = rotate_zyx(y[None], torch.tensor([[math.pi / 2, 0.0, math.pi / 2]], dtype=torch.float64))
    assert torch.allclose(out[0], z, atol=1e-12)


def test_zero_angles_and_fresh_model_are_identity():
    n = torch.nn.functional.normalize(torch.randn(32, 3), dim=-1)
    assert torch.allclose(rotate_zyx(n, torch.zeros(32, 3)), n)
    f_n = NormalCompensation(feature_dim=8, hidden_dim=32)
    out = f_n(torch.rand(32, 3), torch.nn.functional.normalize(torch.randn(32, 3), dim=-1), n, torch.randn(32, 8))
    assert torch.allclose(out, n, atol=1e-7)


def test_training_f_n_alone_explains_a_view_dependent_prior_bias():
    """Fixed geometry (a floor, normal +z), priors tilted toward the viewer by an angle growing with
    grazing: f_n must learn the bias so that the compensated normal matches the prior."""
    torch.manual_seed(0)
    n = 4096
    x = torch.rand(n, 3) * 2 - 1
    x[:, 2] = -0.5
    view = torch.nn.functional.normalize(torch.cat([torch.randn(n, 2), -torch.rand(n, 1) - 0.2], dim=1), dim=-1)
    normal = torch.tensor([0.0, 0.0, 1.0]).expand(n, 3)
    # bias: rotate the true normal toward -view (the camera) by 0.4 * sin(grazing angle)
    toward = torch.nn.functional.normalize(-view - (-view * normal).sum(-1, keepdim=True) * normal, dim=-1)
    cos_view = (-view * normal).sum(-1, keepdim=True)
    tilt = 0.4 * (1 - cos_view**2).sqrt()
    prior = torch.nn.functional.normalize(normal * torch.cos(tilt) + toward * torch.sin(tilt), dim=-1)
    features = torch.zeros(n, 4)

    f_n = NormalCompensation(feature_dim=4, hidden_dim=64, position_frequencies=0, view_frequencies=2)
    angle = lambda a, b: torch.rad2deg(torch.acos((a * b).sum(-1).clamp(-1, 1))).mean().item()
    before = angle(f_n(x, view, normal, features), prior)
    opt = torch.optim.Adam(f_n.parameters(), lr=3e-3)
    for _ in range(400):
        opt.zero_grad()
        loss = (1 - (f_n(x, view, normal, features) * prior).sum(-1)).mean()
        loss.backward()
        opt.step()
    after = angle(f_n(x, view, normal, features), prior)
    assert before > 10.0
    assert after < 1.5, f"compensated-normal error {before:.1f} -> {after:.1f} deg"


def test_compensated_normal_skipping_negligible_weights_matches_the_full_sum():
    torch.manual_seed(0)
    f_n = NormalCompensation(feature_dim=4, hidden_dim=16)
    torch.nn.init.normal_(f_n.mlp[-1].weight, std=0.5)  # non-trivial rotations
    rays, samples = 64, 24
    weights = torch.softmax(torch.randn(rays, samples) * 4, dim=-1) * 0.9
    out = {
        "weights": weights,
        "points": torch.rand(rays, samples, 3),
        "dirs": torch.nn.functional.normalize(torch.randn(rays, samples, 3), dim=-1),
        "normals": torch.nn.functional.normalize(torch.randn(rays, samples, 3), dim=-1),
        "features": torch.randn(rays, samples, 4),
    }
    full = composite(weights, f_n(out["points"], out["dirs"], out["normals"], out["features"]))
    system = NCSDFSystem.__new__(NCSDFSystem)
    torch.nn.Module.__init__(system)
    system.compensation, system.compensation_min_weight = f_n, 1e-3
    fast = system.compensated_normal(out)
    assert (weights <= 1e-3).float().mean() > 0.3  # the test really skips samples
    assert torch.allclose(fast, full, atol=1e-3 * samples)
    system.compensation_min_weight = 0.0
    assert torch.allclose(system.compensated_normal(out), full, atol=1e-6)


def test_elementwise_rotation_equals_the_matrix_product():
    angles = torch.rand(16, 3, dtype=torch.float64) * 2 - 1
    normals = torch.nn.functional.normalize(torch.randn(16, 3, dtype=torch.float64), dim=-1)
    R = rotation_z(angles[:, 2]) @ rotation_y(angles[:, 1]) @ rotation_x(angles[:, 0])
    assert torch.allclose(rotate_zyx(normals, angles), (R @ normals[..., None])[..., 0], atol=1e-12)


def _nontrivial_f_n(detach_inputs: bool) -> NormalCompensation:
    torch.manual_seed(0)
    f_n = NormalCompensation(feature_dim=4, hidden_dim=16, detach_inputs=detach_inputs)
    torch.nn.init.normal_(f_n.mlp[-1].weight, std=0.5)
    return f_n


def test_detached_inputs_reach_the_geometry_only_through_the_rotation():
    """With detach_inputs, d n_comp / d n_sdf is the rotation itself and F_g, x get no gradient."""
    x = torch.rand(8, 3, dtype=torch.float64, requires_grad=True)
    view = torch.nn.functional.normalize(torch.randn(8, 3, dtype=torch.float64), dim=-1)
    n = torch.nn.functional.normalize(torch.randn(8, 3, dtype=torch.float64), dim=-1).requires_grad_(True)
    feat = torch.randn(8, 4, dtype=torch.float64, requires_grad=True)
    f_n = _nontrivial_f_n(detach_inputs=True).double()
    g = torch.randn(8, 3, dtype=torch.float64)
    (f_n(x, view, n, feat) * g).sum().backward()
    angles = f_n.angles(x, view, n, feat).detach()
    R = rotation_z(angles[:, 2]) @ rotation_y(angles[:, 1]) @ rotation_x(angles[:, 0])
    assert torch.allclose(n.grad, (R.transpose(-1, -2) @ g[..., None])[..., 0], atol=1e-12)
    assert x.grad is None and feat.grad is None
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in f_n.mlp[-1].parameters())


def test_attached_inputs_pass_gradients_into_the_features():
    feat = torch.randn(8, 4, requires_grad=True)
    f_n = _nontrivial_f_n(detach_inputs=False)
    n = torch.nn.functional.normalize(torch.randn(8, 3), dim=-1)
    f_n(torch.rand(8, 3), n, n, feat).sum().backward()
    assert feat.grad is not None and feat.grad.abs().sum() > 0


def test_inputs_select_what_f_n_reads():
    torch.manual_seed(0)
    f_n = NormalCompensation(feature_dim=4, hidden_dim=16, inputs=["view", "normal"])
    torch.nn.init.normal_(f_n.mlp[-1].weight, std=0.5)
    view = torch.nn.functional.normalize(torch.randn(8, 3), dim=-1)
    n = torch.nn.functional.normalize(torch.randn(8, 3), dim=-1)
    a = f_n(torch.rand(8, 3), view, n, torch.randn(8, 4))
    b = f_n(torch.rand(8, 3) + 5.0, view, n, torch.randn(8, 4))
    assert torch.equal(a, b)  # position and features are not read
    assert not torch.allclose(a, n, atol=1e-3)  # but the normals are rotated
    assert not torch.allclose(f_n(torch.rand(8, 3), -view, n, torch.randn(8, 4)), a, atol=1e-3)


def test_unknown_or_empty_inputs_are_rejected():
    with pytest.raises(ValueError, match="subset"):
        NormalCompensation(feature_dim=4, inputs=["position", "colour"])
    with pytest.raises(ValueError, match="subset"):
        NormalCompensation(feature_dim=4, inputs=[])


def _stage2_system(texture_gate):
    system = NCSDFSystem.__new__(NCSDFSystem)
    torch.nn.Module.__init__(system)
    system.compensation = _nontrivial_f_n(detach_inputs=True)
    system.compensation_min_weight, system.texture_gate = 0.0, texture_gate
    system._hparams = AttributeDict(normal_error="l1_cos")  # what normal_term reads
    system.prior_filter = None
    system.register_buffer("stage", torch.tensor(1))
    system.set_stage(2)
    return system


def _rays(n=16, samples=8):
    torch.manual_seed(1)
    weights = torch.softmax(torch.randn(n, samples), dim=-1)
    normals = torch.nn.functional.normalize(torch.randn(n, samples, 3), dim=-1)
    out = {
        "weights": weights, "normals": normals, "points": torch.rand(n, samples, 3), "features": torch.randn(n, samples, 4),
        "dirs": torch.nn.functional.normalize(torch.randn(n, samples, 3), dim=-1),
    }
    out["normal"] = (weights[..., None] * normals).sum(1)
    batch = {"rotation": torch.eye(3).expand(n, 3, 3), "normal": torch.nn.functional.normalize(torch.randn(n, 3), dim=-1)}
    return out, batch


def test_texture_gate_compensates_only_textured_rays():
    out, batch = _rays()
    system = _stage2_system(texture_gate=0.2)
    on_sdf = normal_loss(out["normal"], batch["normal"])
    on_comp = normal_loss(system.compensated_normal(out), batch["normal"])
    assert not torch.allclose(on_sdf, on_comp)
    assert torch.allclose(system.normal_term(out, {**batch, "texture": torch.zeros(16)}), on_sdf)
    assert torch.allclose(system.normal_term(out, {**batch, "texture": torch.full((16,), 0.5)}), on_comp)
    half = system.normal_term(out, {**batch, "texture": torch.full((16,), 0.1)})
    assert torch.allclose(half, 0.5 * (on_sdf + on_comp))
    mixed = torch.cat([torch.zeros(8), torch.full((8,), 0.5)])  # f_n runs only on the textured half
    per_sdf = normal_loss_per_ray(out["normal"], batch["normal"])
    per_comp = normal_loss_per_ray(system.compensated_normal(out), batch["normal"])
    expected = torch.cat([per_sdf[:8], per_comp[8:]]).mean()
    assert torch.allclose(system.normal_term(out, {**batch, "texture": mixed}), expected, atol=1e-6)
    system.texture_gate = None  # the paper's stage 2: N_comp everywhere, no texture needed
    assert torch.allclose(system.normal_term(out, batch), on_comp)


def test_texture_gate_without_texture_maps_is_one_clear_error():
    out, batch = _rays()
    with pytest.raises(ValueError, match="sampler=ips"):
        _stage2_system(texture_gate=0.2).normal_term(out, batch)


def test_texture_gate_with_a_sampler_without_texture_stops_the_run_with_one_message(tiny_cfg, capsys):
    from ncsdf.train import run

    cfg = tiny_cfg(["nc=on", "sampler=random", "~eval", "system.compensation.hidden_dim=16"])
    with pytest.raises(SystemExit):
        run(cfg)
    assert "texture_gate needs per-pixel texture maps" in capsys.readouterr().err
    assert not (Path(cfg.run_dir) / "checkpoints").exists()  # stopped at the first step
