"""Generated scene folders: MonoSDF round trip, GT files, cache, determinism, CLI."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import trimesh

from ncsdf.data.readers.monosdf import load_monosdf_normal, read_monosdf
from ncsdf.data.synthetic import SyntheticParams, ensure_scene, generate_scene
from ncsdf.data.synthetic.camera_path import camera_path, intrinsics
from ncsdf.data.synthetic.cli import main
from ncsdf.data.synthetic.generate import room_scale_mat, world_to_normalized_pose
from ncsdf.data.synthetic.layout import build_room
from ncsdf.data.synthetic.materials import MaterialTable
from ncsdf.data.synthetic.priors import simulate_normal_prior
from ncsdf.data.synthetic.raycast import pixel_dirs, render_view

TINY = SyntheticParams(width=32, height=24, n_views=4, preview_views=2)


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory):
    return ensure_scene(TINY, tmp_path_factory.mktemp("cache"), progress=False)


def test_folder_has_monosdf_files_gt_preview_manifest(scene_dir):
    for i in range(TINY.n_views):
        for name in (f"{i:06d}_rgb.png", f"{i:06d}_normal.npy", f"{i:06d}_depth.npy", f"gt/{i:06d}_normal.npy", f"gt/{i:06d}_depth.npy"):
            assert (scene_dir / name).is_file(), name
    for name in ("cameras.npz", "gt_mesh.ply", "preview.png", "manifest.json", "gt/cameras_world.npz"):
        assert (scene_dir / name).is_file(), name
    manifest = json.loads((scene_dir / "manifest.json").read_text())
    assert manifest["params"] == TINY.to_dict()
    assert manifest["key"] == TINY.key() and TINY.key() in scene_dir.name
    assert 0 < manifest["prior_normal_error_deg"]["mean"] < 45
    sheet = cv2.imread(str(scene_dir / "preview.png"))
    assert sheet.shape[1] >= 4 * 240 and sheet.shape[0] > 2 * 240 * TINY.height / TINY.width


def test_round_trip_through_read_monosdf(scene_dir):
    scene = read_monosdf(scene_dir)
    assert scene.num_images == TINY.n_views and (scene.height, scene.width) == (TINY.height, TINY.width)
    assert scene.gt_mesh_path == scene_dir / "gt_mesh.ply"
    room = build_room(TINY)
    poses = camera_path(TINY, room.geometry, room.size)
    K = intrinsics(TINY.width, TINY.height, TINY.fov_deg)
    S = room_scale_mat(room.size)
    np.testing.assert_allclose(scene.scale_mat, S)
    np.testing.assert_allclose(scene.K, np.broadcast_to(K, scene.K.shape), atol=1e-4)
    np.testing.assert_allclose(scene.c2w, world_to_normalized_pose(poses, S), atol=1e-5)
    np.testing.assert_allclose(scene.c2w_world(), poses, atol=1e-5)
    # Normalized camera centres lie inside the unit cube.
    assert np.abs(scene.c2w[:, :3, 3]).max() < 1.0
    # Images (8-bit) and normal priors equal a fresh render + prior simulation.
    table = MaterialTable(room.geometry, room.decor)
    for i in (0, TINY.n_views - 1):
        view = render_view(room.geometry, table, room.decor, K, poses[i], TINY.width, TINY.height, TINY.supersample)
        assert np.abs(scene.images[i] - view.rgb).max() <= 0.5 / 255 + 1e-6
        prior = simulate_normal_prior(view.normal, view.ray_dir, TINY, np.random.default_rng([TINY.seed, 3, i]))
        np.testing.assert_allclose(scene.normals[i], prior, atol=1e-5)
        gt_n = load_monosdf_normal(scene_dir / "gt" / f"{i:06d}_normal.npy", TINY.height, TINY.width)
        np.testing.assert_allclose(gt_n, view.normal, atol=1e-5)


def test_gt_depth_on_disk_is_z_depth_on_the_surface(scene_dir):
    """From the files alone: world point = centre + z * R_world @ ((u-cx)/fx, (v-cy)/fy, 1) has |sdf| < 1e-4 m."""
    scene = read_monosdf(scene_dir)
    sdf = build_room(TINY).geometry.sdf
    c2w = scene.c2w_world()
    for i in range(scene.num_images):
        z = np.load(scene_dir / "gt" / f"{i:06d}_depth.npy")
        assert z.shape == (TINY.height, TINY.width) and z.min() > TINY.camera_clearance
        dirs = pixel_dirs(scene.K[i].astype(np.float64), TINY.width, TINY.height)
        pts = c2w[i, :3, 3] + (z[..., None] * dirs) @ c2w[i, :3, :3].T
        assert np.abs(sdf(pts.reshape(-1, 3))).max() < 1e-4
        # The mono depth prior is an affine, blurred copy: strongly correlated, different scale.
        assert np.corrcoef(z.ravel(), scene.depths[i].ravel())[0, 1] > 0.9


def test_gt_mesh_file_is_metric_and_on_the_sdf(scene_dir):
    mesh = trimesh.load(scene_dir / "gt_mesh.ply", process=False)
    room = build_room(TINY)
    np.testing.assert_allclose(mesh.bounds, [[-room.size[0] / 2, -room.size[1] / 2, 0.0], [room.size[0] / 2, room.size[1] / 2, room.size[2]]], atol=1e-6)
    assert np.abs(room.geometry.sdf(mesh.vertices)).max() < 1e-5


def test_cache_reuses_and_generation_is_deterministic(scene_dir, tmp_path):
    stamp = (scene_dir / "manifest.json").stat().st_mtime_ns
    assert ensure_scene(TINY, scene_dir.parent, progress=False) == scene_dir
    assert (scene_dir / "manifest.json").stat().st_mtime_ns == stamp  # reused, not regenerated
    again = generate_scene(TINY, tmp_path / "again", progress=False)
    for name in ("000000_rgb.png", "000003_normal.npy", "000002_depth.npy", "gt/000001_depth.npy", "gt/000001_normal.npy", "gt_mesh.ply"):
        assert (again / name).read_bytes() == (scene_dir / name).read_bytes(), name
    a, b = np.load(again / "cameras.npz"), np.load(scene_dir / "cameras.npz")
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k])
    other = TINY.with_updates(seed=1)
    assert other.key() != TINY.key()
    assert TINY.with_updates(bias_mode="none").folder_name() != TINY.folder_name()


def test_bias_none_scene_keeps_geometry_and_images(tmp_path, scene_dir):
    none = ensure_scene(TINY.with_updates(bias_mode="none", n_views=1), tmp_path, progress=False)
    assert (none / "000000_rgb.png").read_bytes() == (scene_dir / "000000_rgb.png").read_bytes()
    assert not np.array_equal(np.load(none / "000000_normal.npy"), np.load(scene_dir / "000000_normal.npy"))


def test_cli_writes_and_reuses(tmp_path, capsys):
    args = ["--out", str(tmp_path), "--width", "32", "--height", "24", "--views", "2", "--bias-mode", "none", "--preview-views", "1"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert "wrote" in first and "2 views, 32x24" in first
    params = SyntheticParams(width=32, height=24, n_views=2, bias_mode="none", preview_views=1)
    assert (tmp_path / params.folder_name() / "manifest.json").is_file()
    assert main(args) == 0
    assert "reused cached" in capsys.readouterr().out


def test_cli_rejects_bad_parameters(tmp_path, capsys):
    assert main(["--out", str(tmp_path), "--noise-sigma", "-1"]) == 2
    err = capsys.readouterr().err
    assert "noise_sigma" in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())
