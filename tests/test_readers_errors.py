"""Each bad input gives one SceneError, one line, whose message names the offending file."""

from __future__ import annotations

import json
from functools import partial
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
    assert "\n" not in msg, msg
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


def test_monosdf_missing_normal_names_the_file(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000001_normal.npy").unlink()
    msg = expect(read_monosdf, root, str(root / "000001_normal.npy"), "missing normal prior for 000001_rgb.png")
    assert msg.startswith(f"{root / '000001_normal.npy'}: "), msg


def test_monosdf_several_missing_priors_are_listed(tmp_path):
    root = write_monosdf(room_scene(13, 8, 6), tmp_path / "m")
    for i in range(1, 13):
        (root / f"{i:06d}_normal.npy").unlink()
    msg = expect(read_monosdf, root, "000001_normal.npy", "12 of 13 normal prior files are missing", "and 2 more")
    assert all(f"{i:06d}_normal.npy" in msg for i in range(1, 11)), msg
    assert "000011_normal.npy" not in msg, msg


def test_monosdf_unpaired_prior_name(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000001_normal.npy").rename(root / "000007_normal.npy")
    expect(read_monosdf, root, "000001_normal.npy", "missing", "000001_rgb.png", "000007_normal.npy",
           "without an image")


def test_monosdf_prior_without_image(scene, tmp_path):
    root = _mono(scene, tmp_path)
    np.save(root / "000005_normal.npy", np.load(root / "000000_normal.npy"))
    expect(read_monosdf, root, str(root / "000005_normal.npy"), "normal prior has no image", "000005_rgb.png")
    (root / "000005_normal.npy").unlink()
    np.save(root / "000009_depth.npy", np.load(root / "000000_depth.npy"))
    expect(read_monosdf, root, str(root / "000009_depth.npy"), "depth prior has no image", "000009_rgb.png")


def test_monosdf_missing_depth_names_the_file(scene, tmp_path):
    root = _mono(scene, tmp_path)
    (root / "000002_depth.npy").unlink()
    expect(read_monosdf, root, str(root / "000002_depth.npy"), "missing depth prior for 000002_rgb.png")


def test_monosdf_camera_count_mismatch(scene, tmp_path):
    root = _mono(scene, tmp_path)
    _save_cams(root, world_mat_2=None, scale_mat_2=None)
    expect(read_monosdf, root, "cameras.npz", "3 images", "[2]", "000002_rgb.png")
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


def test_sdfstudio_missing_images_are_listed(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "000000_rgb.png").unlink()
    (root / "000002_rgb.png").unlink()
    expect(read_sdfstudio, root, str(root / "000000_rgb.png"), "missing image for frames[0]",
           "2 of 3 image files are missing: 000000_rgb.png, 000002_rgb.png")


def test_sdfstudio_missing_normal_file(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "000001_normal.npy").unlink()
    msg = expect(read_sdfstudio, root, str(root / "000001_normal.npy"), "missing normal prior for frames[1]",
                 "000001_rgb.png", "mono_normal_path")
    assert msg.startswith(f"{root / '000001_normal.npy'}: "), msg


def test_sdfstudio_missing_depth_file(scene, tmp_path):
    root, _ = _sdf(scene, tmp_path)
    (root / "000002_depth.npy").unlink()
    expect(read_sdfstudio, root, str(root / "000002_depth.npy"), "missing depth prior for frames[2]",
           "000002_rgb.png", "mono_depth_path")
    assert read_sdfstudio(root, load_depth=False).depths is None  # not needed, not checked


def test_sdfstudio_missing_normal_path_key(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    del meta["frames"][2]["mono_normal_path"]
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "frames[2]", "mono_normal_path")


def test_sdfstudio_depth_count_mismatch(scene, tmp_path):
    root, meta = _sdf(scene, tmp_path)
    del meta["frames"][0]["mono_depth_path"]
    _put(root, meta)
    expect(read_sdfstudio, root, "meta_data.json", "3 frames but only 2", "frames[0] (000000_rgb.png)")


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
    expect(read_icl, root, "livingRoom0.gt.sim", "2 poses but 3 images", "image without a pose: 2.png")


def test_icl_missing_image_is_named(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "rgb" / "1.png").unlink()
    expect(read_icl, root, "livingRoom0.gt.sim", "3 poses but 2 images", "missing image 1.png")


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
    msg = expect(read_icl, root, str(root / "normal" / "2.npy"), "missing normal prior for rgb/2.png")
    assert msg.startswith(f"{root / 'normal' / '2.npy'}: "), msg


def test_icl_misnamed_normal_files_are_listed(scene, tmp_path):
    root = _icl(scene, tmp_path)
    for i in range(3):
        (root / "normal" / f"{i}.npy").rename(root / "normal" / f"{i:06d}.npy")
    expect(read_icl, root, str(root / "normal" / "0.npy"), "missing normal prior for rgb/0.png",
           "3 of 3 normal prior files are missing: normal/0.npy, normal/1.npy, normal/2.npy",
           "without an image: normal/000000.npy (no rgb/000000.png)")


def test_icl_missing_depth_file(scene, tmp_path):
    root = write_icl(scene, tmp_path / "lr_kt0", depth_dir="mono_depth")
    read = partial(read_icl, depth_dir="mono_depth")
    assert read(root).depths is not None
    (root / "mono_depth" / "1.npy").unlink()
    expect(read, root, str(root / "mono_depth" / "1.npy"), "missing depth prior for rgb/1.png")
    expect(partial(read_icl, depth_dir="nope"), root, str(root / "nope"), "missing depth prior folder")


def test_icl_stride_checks_only_kept_frames(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "normal" / "1.npy").unlink()  # frame 1 is skipped with stride 2
    assert read_icl(root, frame_stride=2).num_images == 2


def test_icl_normal_wrong_shape(scene, tmp_path):
    root = _icl(scene, tmp_path)
    np.save(root / "normal" / "1.npy", np.full((3, 6, 8), 0.5, np.float32))
    expect(read_icl, root, "1.npy", "(3, 12, 16)")


def test_icl_tum_trajectory_errors(scene, tmp_path):
    root = _icl(scene, tmp_path)
    (root / "livingRoom0.gt.freiburg").write_text("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 0\n")
    with pytest.raises(SceneError, match="livingRoom0.gt.freiburg"):
        read_icl(root, pose_format="freiburg")
