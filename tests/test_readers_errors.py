"""Each bad input gives one SceneError whose message names the offending file."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from test_readers_fixtures import room_scene

from ncsdf.data.readers.icl import read_icl, write_icl
from ncsdf.data.readers.monosdf import read_monosdf, write_monosdf
from ncsdf.data.readers.sdfstudio import read_sdfstudio, write_sdfstudio
from ncsdf.data.scene import SceneError


@pytest.fixture(scope="module")
def scene():
    return room_scene(3, 16, 12)


def expect(read, root: Path, names: str, *words: str) -> str:
    with pytest.raises(SceneError) as info:
        read(root)
    msg = str(info.value)
    assert names in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


# ---- MonoSDF ---------------------------------------------------------------------------------------

def _mono(scene, tmp_path) -> Path:
    return write_monosdf(scene, tmp_path / "m")


def _save_cams(root: Path, **changes):
    cams = dict(np.load(root / "cameras.npz"))
    cams.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        cams.pop(k)
    np.savez(root / "cameras.npz", **cams)


def test_monosdf_missing_scene_dir(tmp_path):
    expect(read_monosdf, tmp_path / "nope", "nope", "missing")


def test_monosdf_missing_cameras(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "cameras.npz").unlink()
    expect(read_monosdf, root, "cameras.npz", "missing")


def test_monosdf_missing_normal_is_count_mismatch(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000001_normal.npy").unlink()
    expect(read_monosdf, root, str(root), "3 *_rgb.png images but 2 *_normal.npy")


def test_monosdf_unpaired_prior_name(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000001_normal.npy").rename(root / "000007_normal.npy")
    expect(read_monosdf, root, "000001_normal.npy", "missing", "000001_rgb.png")


def test_monosdf_depth_count_mismatch(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000002_depth.npy").unlink()
    expect(read_monosdf, root, str(root), "but 2 *_depth.npy")


def test_monosdf_camera_count_mismatch(scene, tmp_path):
    root = _mono(scene, tmp_path)
    _save_cams(root, world_mat_2=None, scale_mat_2=None)
    expect(read_monosdf, root, "cameras.npz", "3 images", "[2]")
    root = _mono(scene, tmp_path / "extra")
    cams = dict(np.load(root / "cameras.npz"))
    _save_cams(root, world_mat_3=cams["world_mat_0"], scale_mat_3=cams["scale_mat_0"])
    expect(read_monosdf, root, "cameras.npz", "4 cameras", "world_mat_3")


def test_monosdf_image_sizes_differ(scene, tmp_path):
    root = _mono(scene, tmp_path)
    cv2.imwrite(str(root / "000002_rgb.png"), np.zeros((10, 16, 3), np.uint8))
    expect(read_monosdf, root, "000002_rgb.png", "differs", "000000_rgb.png")


def test_monosdf_unreadable_image(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000001_rgb.png").write_bytes(b"not a png")
    expect(read_monosdf, root, "000001_rgb.png", "cannot be read")


def test_monosdf_normal_wrong_shape(scene, tmp_path):
    root = _mono(scene, tmp_path)
    n = np.load(root / "000001_normal.npy")
    np.save(root / "000001_normal.npy", n.transpose(1, 2, 0))
    expect(read_monosdf, root, "000001_normal.npy", "(3, 12, 16)", "channel-first")


def test_monosdf_normal_wrong_range(scene, tmp_path):
    root = _mono(scene, tmp_path)
    np.save(root / "000000_normal.npy", scene.normals[0].transpose(2, 0, 1))  # raw [-1, 1], not encoded
    expect(read_monosdf, root, "000000_normal.npy", "[0, 1]")


def test_monosdf_normal_not_unit(scene, tmp_path):
    root = _mono(scene, tmp_path)
    np.save(root / "000002_normal.npy", (0.5 * scene.normals[2].transpose(2, 0, 1)) * 0.5 + 0.5)
    expect(read_monosdf, root, "000002_normal.npy", "not unit length")


def test_monosdf_normal_non_finite(scene, tmp_path):
    root = _mono(scene, tmp_path)
    n = np.load(root / "000001_normal.npy")
    n[0, 3, 3] = np.nan
    np.save(root / "000001_normal.npy", n)
    expect(read_monosdf, root, "000001_normal.npy", "non-finite")


def test_monosdf_depth_wrong_shape(scene, tmp_path):
    root = _mono(scene, tmp_path)
    np.save(root / "000001_depth.npy", np.ones((12, 15), np.float32))
    expect(read_monosdf, root, "000001_depth.npy", "(12, 16)")


def test_monosdf_non_finite_pose(scene, tmp_path):
    root = _mono(scene, tmp_path)
    wm = np.load(root / "cameras.npz")["world_mat_1"].copy()
    wm[0, 3] = np.inf
    _save_cams(root, world_mat_1=wm)
    expect(read_monosdf, root, "cameras.npz", "world_mat_1", "non-finite")


def test_monosdf_camera_does_not_decompose(scene, tmp_path):
    root = _mono(scene, tmp_path)
    wm = np.load(root / "cameras.npz")["world_mat_2"].copy()
    wm[2, :3] = wm[1, :3]  # rank-deficient 3x3 block
    _save_cams(root, world_mat_2=wm)
    expect(read_monosdf, root, "cameras.npz", "world_mat_2", "does not decompose")


# ---- sdfstudio -------------------------------------------------------------------------------------

def _sdf(scene, tmp_path) -> tuple[Path, dict]:
    root = write_sdfstudio(scene, tmp_path / "s")
    return root, json.loads((root / "meta_data.json").read_text())


def _put(root: Path, meta: dict) -> None:
    (root / "meta_data.json").write_text(json.dumps(meta))


def test_sdfstudio_missing_meta(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "meta_data.json").unlink()
    expect(read_sdfstudio, root, "meta_data.json", "missing")


def test_sdfstudio_invalid_json(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "meta_data.json").write_text("{ not json")
    expect(read_sdfstudio, root, "meta_data.json", "not valid JSON")


def test_sdfstudio_missing_image_file(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "000001_rgb.png").unlink()
    expect(read_sdfstudio, root, "000001_rgb.png", "missing")


def test_sdfstudio_missing_normal_path_key(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    del meta["frames"][2]["mono_normal_path"]
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "frames[2]", "mono_normal_path")


def test_sdfstudio_depth_count_mismatch(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    del meta["frames"][0]["mono_depth_path"]
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "3 frames but only 2")


def test_sdfstudio_unsupported_camera_model(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["camera_model"] = "OPENCV_FISHEYE"
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "OPENCV_FISHEYE")


def test_sdfstudio_size_disagrees_with_meta(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["height"] = 13
    _put(root, meta)
    expect(read_sdfstudio, root, "000000_rgb.png", "height=13")


def test_sdfstudio_image_sizes_differ(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    cv2.imwrite(str(root / "000001_rgb.png"), np.zeros((12, 17, 3), np.uint8))
    expect(read_sdfstudio, root, "000001_rgb.png", "differs")


def test_sdfstudio_non_finite_pose(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["frames"][1]["camtoworld"][0][3] = float("nan")
    (root / "meta_data.json").write_text(json.dumps(meta).replace("NaN", "NaN"))
    expect(read_sdfstudio, root, "meta_data.json", "frames[1]", "non-finite")


def test_sdfstudio_pose_not_rigid(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["frames"][0]["camtoworld"][0][0] *= 2
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "frames[0]", "not a rigid")


def test_sdfstudio_intrinsics_wrong_shape(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["frames"][2]["intrinsics"] = [[1, 0, 0], [0, 1, 0]]
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "frames[2]", "intrinsics")


def test_sdfstudio_normal_not_unit(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    np.save(root / "000000_normal.npy", np.full((3, 12, 16), 0.5, np.float32))
    expect(read_sdfstudio, root, "000000_normal.npy", "not unit length")


def test_sdfstudio_worldtogt_not_similarity(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    meta["worldtogt"] = np.diag([1.0, 2.0, 1.0, 1.0]).tolist()
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "worldtogt", "similarity")


# ---- ICL-NUIM --------------------------------------------------------------------------------------

def _icl(scene, tmp_path) -> Path:
    return write_icl(scene, tmp_path / "lr_kt0")


def test_icl_missing_pose_file(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "livingRoom0.gt.sim").unlink()
    expect(read_icl, root, str(root), "*.gt.sim")


def test_icl_missing_rgb_folder(tmp_path):
    (tmp_path / "lr").mkdir()
    expect(read_icl, tmp_path / "lr", "rgb", "missing")


def test_icl_pose_count_mismatch(scene, tmp_path):
    root = _icl(scene, tmp_path)
    rows = np.loadtxt(root / "livingRoom0.gt.sim")
    np.savetxt(root / "livingRoom0.gt.sim", rows[:6])
    expect(read_icl, root, "livingRoom0.gt.sim", "2 poses but 3 images")


def test_icl_malformed_pose_file(scene, tmp_path):
    root = _icl(scene, tmp_path)
    rows = np.loadtxt(root / "livingRoom0.gt.sim")
    np.savetxt(root / "livingRoom0.gt.sim", rows[:-1])
    expect(read_icl, root, "livingRoom0.gt.sim", "3 rows of 4")


def test_icl_non_finite_pose(scene, tmp_path):
    root = _icl(scene, tmp_path)
    rows = np.loadtxt(root / "livingRoom0.gt.sim")
    rows[4, 3] = np.inf
    np.savetxt(root / "livingRoom0.gt.sim", rows)
    expect(read_icl, root, "livingRoom0.gt.sim", "frame 1", "non-finite")


def test_icl_missing_normal_folder(scene, tmp_path):
    root = _icl(scene, tmp_path)
    for p in (root / "normal").iterdir():
        p.unlink()
    (root / "normal").rmdir()
    expect(read_icl, root, "normal", "missing", "docs/datasets.md")


def test_icl_missing_normal_file(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "normal" / "2.npy").unlink()
    expect(read_icl, root, "2.npy", "missing")


def test_icl_normal_wrong_shape(scene, tmp_path):
    root = _icl(scene, tmp_path)
    np.save(root / "normal" / "1.npy", np.full((3, 6, 8), 0.5, np.float32))
    expect(read_icl, root, "1.npy", "(3, 12, 16)")


def test_icl_tum_trajectory_errors(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "livingRoom0.gt.freiburg").write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0\n")
    with pytest.raises(SceneError, match="livingRoom0.gt.freiburg"):
        read_icl(root, pose_format="freiburg")
