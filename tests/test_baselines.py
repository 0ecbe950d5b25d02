"""The baselines' pieces: VolSDF's density, MonoSDF's depth loss and smoothness, one-image batches, the depth
prior's validation, and every `method=` preset trained a few steps through launch.py."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import compose_config

from ncsdf.data.analytic import AnalyticRoom, render_analytic_scene
from ncsdf.data.modules.scannet import ScanNetDataModule
from ncsdf.data.readers.monosdf import write_monosdf
from ncsdf.data.samplers import RandomPixelSampler
from ncsdf.data.scene import SceneError
from ncsdf.models.density import LaplaceDensity, NeuSDensity, laplace_cdf
from ncsdf.render.neus import neus_alpha
from ncsdf.systems.losses import depth_loss, normal_angle_per_ray, smoothness_loss, solve_scale_shift

ROOT = Path(__file__).resolve().parents[1]
METHODS = ["neus", "volsdf", "monosdf_mlp", "monosdf_grid", "neuris", "ncsdf"]


def test_volsdf_opacity_matches_a_hand_computed_laplace_cdf():
    density = LaplaceDensity(init_beta=0.1, beta_min=0.0)
    sdf = torch.tensor([[0.05, 0.0, -0.2]])
    dists = torch.tensor([[0.02, 0.03, 0.01]])
    # Psi_beta(-s): s = 0.05 -> 0.5 exp(-0.5); s = 0 -> 0.5; s = -0.2 -> 1 - 0.5 exp(-2); sigma = Psi / beta
    sigma = torch.tensor([[0.5 * math.exp(-0.5), 0.5, 1 - 0.5 * math.exp(-2.0)]]) / 0.1
    expected = 1.0 - torch.exp(-sigma * dists)
    alpha = density.alpha(sdf, true_cos=torch.zeros_like(sdf), dists=dists)
    torch.testing.assert_close(alpha, expected, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(laplace_cdf(torch.tensor([0.0, 0.3]), torch.tensor(0.1)),
                               torch.tensor([0.5, 1 - 0.5 * math.exp(-3.0)]))
    alpha.sum().backward()  # beta is learned
    assert density.beta_param.grad is not None and density.beta_param.grad.abs() > 0


def test_laplace_density_keeps_beta_above_its_minimum():
    density = LaplaceDensity(init_beta=0.1, beta_min=1e-4)
    with torch.no_grad():
        density.beta_param.fill_(-1e-6)
    assert density.beta().item() == pytest.approx(1e-4 + 1e-6)
    with pytest.raises(ValueError, match="init_beta"):
        LaplaceDensity(init_beta=0.0)


def test_neus_density_alpha_is_the_neus_section_opacity():
    density = NeuSDensity(init_inv_s=20.0)
    sdf, cos, dists = torch.tensor([[0.1, -0.05]]), torch.tensor([[-1.0, -0.5]]), torch.tensor([[0.04, 0.02]])
    expected = neus_alpha(sdf - cos * dists * 0.5, sdf + cos * dists * 0.5, density())
    torch.testing.assert_close(density.alpha(sdf, cos, dists, cos_anneal_ratio=1.0), expected)


def test_scale_and_shift_are_recovered_exactly_and_per_image():
    gen = torch.Generator().manual_seed(0)
    pred = torch.rand(300, generator=gen, dtype=torch.float64) * 3 + 0.5
    image = torch.arange(300) % 3
    target = torch.empty_like(pred)
    truth = {0: (2.5, 0.3), 1: (0.4, -1.2)}
    for i, (scale, shift) in truth.items():
        target[image == i] = scale * pred[image == i] + shift
    target[image == 2] = torch.rand(100, generator=gen, dtype=torch.float64) * 100  # another image: noise
    scale, shift, solved = solve_scale_shift(pred, target, image, 3, torch.ones_like(pred))
    assert solved.all()
    for i, (s, t) in truth.items():
        assert scale[i].item() == pytest.approx(s, abs=1e-10) and shift[i].item() == pytest.approx(t, abs=1e-10)
    # the loss is zero on the images whose depths are affine to the prior, whatever the others hold
    only_affine = image < 2
    zero = depth_loss(pred[only_affine], target[only_affine], image[only_affine], torch.ones(200, dtype=torch.bool))
    assert zero.item() == pytest.approx(0.0, abs=1e-18)
    assert depth_loss(pred, target, image, torch.ones(300, dtype=torch.bool)).item() > 1.0


def test_depth_loss_skips_images_with_too_few_rays_and_masked_rays():
    pred = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, 9.0], requires_grad=True)
    prior = torch.tensor([2.0, 4.0, 6.0, 8.0, 10.0, 0.0])
    image = torch.tensor([0, 0, 0, 0, 0, 1])  # image 1 has a single ray: not solvable
    mask = torch.tensor([True, True, True, True, True, True])
    assert depth_loss(pred, prior, image, mask, min_rays=3).item() == pytest.approx(0.0, abs=1e-10)
    off_mask = torch.tensor([True, True, True, False, False, True])
    bad_prior = prior.clone()
    bad_prior[3:5] = 100.0  # outliers on masked-out rays change nothing
    assert depth_loss(pred, bad_prior, image, off_mask, min_rays=3).item() == pytest.approx(0.0, abs=1e-10)
    wrong = depth_loss(pred, torch.tensor([2.0, 4.0, 6.0, 1.0, 10.0, 0.0]), image, mask, min_rays=3)
    wrong.backward()
    assert wrong.item() > 0 and pred.grad.abs().sum() > 0  # gradients reach the rendered depth


def test_smoothness_is_zero_on_a_plane_and_positive_on_a_small_sphere():
    pts = torch.rand(256, 3) - 0.5
    nbr = pts + (torch.rand_like(pts) - 0.5) * 0.01
    plane = lambda p: torch.tensor([0.0, 0.0, 2.0]).expand_as(p)  # constant gradient of s = 2z
    assert smoothness_loss(plane(pts), plane(nbr)).item() == pytest.approx(0.0, abs=1e-7)
    sphere = lambda p: p / p.norm(dim=-1, keepdim=True)  # gradient of |p| - r
    small = torch.nn.functional.normalize(torch.randn(256, 3), dim=-1) * 0.02
    assert smoothness_loss(sphere(small), sphere(small + (torch.rand_like(small) - 0.5) * 0.01)).item() > 0.05


def test_angle_normal_error_is_the_angle_in_radians():
    a = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    b = torch.tensor([[0.0, 1.0, 0.0], [0.0, 2.0, 2.0]])
    torch.testing.assert_close(normal_angle_per_ray(a, b), torch.tensor([math.pi / 2, math.pi / 4]), atol=1e-4, rtol=0)


def test_one_image_batches_draw_every_ray_from_one_image():
    scene = render_analytic_scene(AnalyticRoom(), 4, 16, 12, seed=0)
    sampler = RandomPixelSampler(scene, seed=3, images_per_batch=1)
    hw = scene.height * scene.width
    images = set()
    for step in range(6):
        index = sampler.sample(128, step, 6)
        assert len(set((index // hw).tolist())) == 1 and int(index.max()) < scene.num_images * hw
        images |= set((index // hw).tolist())
    assert len(images) > 1  # a new image each step
    assert len(set((RandomPixelSampler(scene, seed=3, images_per_batch=2).sample(128, 0, 1) // hw).tolist())) == 2
    with pytest.raises(ValueError, match="images_per_batch"):
        RandomPixelSampler(scene, images_per_batch=5)


def _monosdf_scene(tmp_path: Path) -> Path:
    """A tiny scene in MonoSDF's ScanNet layout (<root>/scannet/scan1), with depth priors."""
    scene = render_analytic_scene(AnalyticRoom(), 3, 16, 12, seed=0)
    root = tmp_path / "scannet" / "scan1"
    write_monosdf(scene, root)
    return root


def _datamodule(tmp_path: Path, load_depth: bool) -> ScanNetDataModule:
    return ScanNetDataModule(data_root=str(tmp_path), scene_id="scene0050_00", require_eval_assets=False,
                             sampler=partial(RandomPixelSampler), load_depth=load_depth)


def test_depth_priors_are_loaded_and_batched_when_the_method_needs_them(tmp_path):
    root = _monosdf_scene(tmp_path)
    dm = _datamodule(tmp_path, load_depth=True)
    dm.setup()
    expected = np.load(root / "000001_depth.npy")
    batch = dm.bank.rays(torch.tensor([dm.scene.height * dm.scene.width + 5]))
    assert batch["depth"].item() == pytest.approx(float(expected.reshape(-1)[5]))
    assert batch["image"].tolist() == [1] and batch["uv"].tolist() == [[5.0, 0.0]]


def test_bad_depth_input_is_rejected_with_the_file_named_and_ignored_when_not_needed(tmp_path):
    root = _monosdf_scene(tmp_path)
    np.save(root / "000001_depth.npy", np.zeros((5, 5), np.float32))  # wrong shape
    with pytest.raises(SceneError, match="000001_depth.npy"):
        _datamodule(tmp_path, load_depth=True).setup()
    dm = _datamodule(tmp_path, load_depth=False)
    dm.setup()  # not needed: not read, not checked
    assert dm.scene.depths is None and "depth" not in dm.bank.rays(torch.tensor([0]))
    for path in root.glob("*_depth.npy"):
        path.unlink()
    with pytest.raises(SceneError, match=r"scan1: depth=on .*NNNNNN_depth.npy"):
        _datamodule(tmp_path, load_depth=True).setup()


def test_every_method_preset_trains_and_is_scored_through_launch_py(tmp_path):
    sweep_dir = tmp_path / "sweep"
    cmd = [
        sys.executable, "launch.py", "-m", "+experiment=baselines", "dataset=analytic/tiny", "schedule=smoke",
        "schedule.max_steps=8", "schedule.val_every=8", "schedule.stage2_start=4", "schedule.mesh_resolution=40",
        "schedule.rays_per_batch=128", "machine.threads=1", "trainer.log_every_n_steps=2",
        f"hydra.sweep.dir={sweep_dir}", "hydra.sweep.subdir=${hydra.job.num}",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = list(csv.DictReader((sweep_dir / "jobs.csv").open()))
    assert [r["overrides"] for r in rows] == [f"method={m}" for m in METHODS]
    assert all(r["fscore"] != "" and math.isfinite(float(r["fscore"])) for r in rows)
    summary = (sweep_dir / "summary.md").read_text()
    for name in ("NeuS", "VolSDF", "MonoSDF-MLP", "MonoSDF-Grid", "NeuRIS", "NC-SDF (ours)"):
        assert f"| {name} |" in summary
    logged = {}
    for job, method in enumerate(METHODS):
        metrics_csv = next((sweep_dir / str(job)).glob("csv/*/metrics.csv"))
        logged[method] = set(next(csv.reader(metrics_csv.open())))
    assert "train/beta" in logged["volsdf"] and "train/inv_s" in logged["neus"]
    assert {"train/loss_depth", "train/loss_smooth", "train/beta"} <= logged["monosdf_grid"]
    assert "train/loss_normal" not in logged["neus"] and "train/loss_normal" not in logged["volsdf"]
    assert "train/prior_kept_fraction" in logged["neuris"]


@pytest.mark.parametrize("method", ["monosdf_mlp", "monosdf_grid"])
def test_depth_off_on_the_command_line_turns_a_presets_depth_loss_off(method):
    on = compose_config([f"method={method}"])
    off = compose_config([f"method={method}", "depth=off"])
    assert on.system.lambda_d == 0.1 and on.dataset.load_depth is True
    assert off.system.lambda_d == 0.0 and off.dataset.load_depth is False
    assert off.system.lambda_smooth == on.system.lambda_smooth == 0.005  # the rest of the preset stays
