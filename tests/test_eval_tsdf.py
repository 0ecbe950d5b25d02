"""TSDF re-fusion and the monosdf protocol on a box room with a known surface."""

import numpy as np
import pytest
import trimesh

from ncsdf.eval.cameras import EvalCameras, load_scannet_cameras
from ncsdf.eval.protocols import EvalSettings, evaluate_meshes
from ncsdf.eval.refuse import refuse_mesh

K = np.array([[40.0, 0, 39.5], [0, 40.0, 29.5], [0, 0, 1]])
W, H = 80, 60


def room(subdivisions: int = 2) -> trimesh.Trimesh:
    """A 2 m cube seen from inside (faces point inwards)."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    box.invert()
    for _ in range(subdivisions):
        box = box.subdivide()
    return box


def look_at(target) -> np.ndarray:
    z = np.asarray(target, float) / np.linalg.norm(target)
    x = np.cross(z, [0, 0, 1.0]) if abs(z[2]) < 0.99 else np.array([1.0, 0, 0])
    x /= np.linalg.norm(x)
    c2w = np.eye(4)
    c2w[:3, :3] = np.stack([x, np.cross(z, x), z], 1)
    return c2w


def inside_cameras() -> np.ndarray:
    dirs = [[np.cos(a), np.sin(a), e] for a in np.linspace(0, 2 * np.pi, 6, endpoint=False) for e in (-0.7, 0.7)]
    dirs += [[0.01, 0, 1.0], [0.01, 0, -1.0]]
    return np.stack([look_at(d) for d in dirs])


def test_fusion_gives_back_the_surface():
    cams = EvalCameras(K=K, c2w=inside_cameras(), width=W, height=H)
    mesh = refuse_mesh(room(), cams, voxel_length=0.04, sdf_trunc=0.12)
    assert len(mesh.faces) > 1000
    off_wall = np.abs(np.abs(mesh.vertices).max(1) - 1.0)
    assert off_wall.max() < 0.02  # within half a voxel of the walls
    assert off_wall.mean() < 0.005
    assert mesh.area == pytest.approx(24.0, rel=0.05)  # the whole room came back
    assert np.all((mesh.face_normals * mesh.triangles_center).sum(1) < 0)  # faces towards free space


def test_depth_cutoff_removes_far_surfaces():
    def wall(x0, x1, z):
        v = np.array([[x0, -2, z], [x1, -2, z], [x1, 2, z], [x0, 2, z]], float)
        return trimesh.Trimesh(v, [[0, 2, 1], [0, 3, 2]], process=False)

    scene = trimesh.util.concatenate([wall(-2.0, 0.0, 1.0), wall(0.0, 6.0, 3.0)])  # near left, far right
    cams = EvalCameras(K=K, c2w=np.eye(4)[None], width=W, height=H)
    cut = refuse_mesh(scene, cams, voxel_length=0.04, sdf_trunc=0.12, depth_trunc=2.0)
    full = refuse_mesh(scene, cams, voxel_length=0.04, sdf_trunc=0.12, depth_trunc=5.0)
    assert len(cut.vertices) > 0 and np.abs(cut.vertices[:, 2] - 1.0).max() < 0.03
    assert np.abs(full.vertices[:, 2] - 3.0).min() < 0.03  # the far wall is there without the cut-off


def write_scannet_layout(root, poses, K4) -> None:
    (root / "pose").mkdir(parents=True)
    (root / "intrinsic").mkdir()
    np.savetxt(root / "intrinsic" / "intrinsic_color.txt", K4)
    for i, p in enumerate(poses):
        np.savetxt(root / "pose" / f"{i}.txt", p)


def test_scannet_loader_strides_and_skips_invalid(tmp_path):
    poses = [np.eye(4) for _ in range(25)]
    for i in range(25):
        poses[i][0, 3] = i
    poses[10] = np.full((4, 4), -np.inf)  # lost tracking
    write_scannet_layout(tmp_path, poses, np.eye(4))
    cams = load_scannet_cameras(tmp_path, stride=10)
    # Frames 0, 10, 20 in numeric (not lexical) order; frame 10 is invalid and dropped.
    assert cams.c2w[:, 0, 3].tolist() == [0.0, 20.0]
    assert (cams.width, cams.height) == (1296, 968)


def test_monosdf_protocol_on_the_room(tmp_path):
    poses = inside_cameras()
    frames = np.repeat(poses, 10, axis=0)  # every 10th frame is used: the same 14 views
    K4 = np.eye(4)
    K4[:3, :3] = K
    write_scannet_layout(tmp_path, frames, K4)
    cams = load_scannet_cameras(tmp_path, stride=10, width=W, height=H)
    assert len(cams) == len(poses)
    s = EvalSettings("monosdf", 0.05, tsdf_voxel=0.04, tsdf_trunc=0.12, width=W, height=H)
    shifted = room()
    shifted.vertices[:, 2] += 0.03  # a prediction 3 cm off in height
    gt = room(6)  # vertices every ~3 cm: the vertex point set needs a dense GT
    r = evaluate_meshes(shifted, gt, s, cams)
    assert r.metrics["prec"] > 0.97 and r.metrics["recall"] > 0.97
    assert 0.005 < r.metrics["acc"] < 0.03
    assert r.params["tsdf_voxel"] == 0.04 and r.params["points"] == "vertices"


@pytest.mark.parametrize("shift, expected_dz", [(False, 0.0), (True, 0.025)])
def test_half_pixel_shift_reproduces_monosdf_offset(shift, expected_dz):
    """A wall tilted 45 degrees (camera-frame z = 2 + x): MonoSDF's half-pixel mismatch gives each pixel
    the depth of the ray half a pixel to its right, which moves the fused wall by about 2 / fx = 2.5 cm
    in z (fx = 40 px); consistent pixel centres give the wall back."""
    v = np.array([[-1.5, -2, 0.5], [1.5, -2, 3.5], [1.5, 2, 3.5], [-1.5, 2, 0.5]], float)
    wall = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)
    wall.fix_normals()
    cams = EvalCameras(K=K, c2w=np.eye(4)[None], width=W, height=H)
    fused = refuse_mesh(wall, cams, voxel_length=0.01, sdf_trunc=0.03, cull_backfaces=False, half_pixel_shift=shift)
    x, z = fused.vertices[:, 0], fused.vertices[:, 2]
    central = np.abs(x) < 0.3  # near the optical axis, where the offset is 2 / fx / (1 - x/z) ~ 2 / fx
    dz = z[central] - (2.0 + x[central])
    assert central.sum() > 100
    assert np.median(dz) == pytest.approx(expected_dz, abs=0.006)


def test_monosdf_settings_record_the_half_pixel_choice():
    assert EvalSettings("monosdf").params("monosdf", "vertices")["half_pixel_shift"] is True
    assert EvalSettings("monosdf", half_pixel_shift=False).params("monosdf", "vertices")["half_pixel_shift"] is False
