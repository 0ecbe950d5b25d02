"""Every reader yields the same cameras and priors: a metric world point projects to the same pixel
through each, and a wall's prior normal rotated to world matches the room's exact normal."""

from __future__ import annotations

import numpy as np
import pytest
from test_readers_fixtures import ROOM, room_scene, trace

from ncsdf.data.readers.icl import ICL_CX, ICL_CY, ICL_FX, ICL_FY, read_icl, write_icl
from ncsdf.data.readers.monosdf import read_monosdf, write_monosdf
from ncsdf.data.readers.sdfstudio import read_sdfstudio, write_sdfstudio
from ncsdf.data.scene import Scene

W, H = 32, 24


def project(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Pixels (N_cam, P, 2) of metric world points through the scene's metric cameras."""
    w2c = np.linalg.inv(scene.c2w_world())
    cam = points @ w2c[:, :3, :3].transpose(0, 2, 1) + w2c[:, None, :3, 3]
    pix = cam @ scene.K.astype(np.float64).transpose(0, 2, 1)
    return pix[..., :2] / pix[..., 2:]


def project_normalized(scene: Scene, points: np.ndarray) -> np.ndarray:
    """The same through the normalized-frame cameras (points mapped by inv(scale_mat))."""
    inv = np.linalg.inv(scene.scale_mat)
    p = points @ inv[:3, :3].T + inv[:3, 3]
    w2c = np.linalg.inv(scene.c2w.astype(np.float64))
    cam = p @ w2c[:, :3, :3].transpose(0, 2, 1) + w2c[:, None, :3, 3]
    pix = cam @ scene.K.astype(np.float64).transpose(0, 2, 1)
    return pix[..., :2] / pix[..., 2:]


@pytest.fixture(scope="module")
def truth() -> Scene:
    return room_scene(4, W, H)


@pytest.fixture(scope="module")
def loaded(truth, tmp_path_factory) -> dict[str, Scene]:
    base = tmp_path_factory.mktemp("formats")
    return {
        "monosdf": read_monosdf(write_monosdf(truth, base / "monosdf")),
        "sdfstudio": read_sdfstudio(write_sdfstudio(truth, base / "sdfstudio")),
        "sdfstudio_box": read_sdfstudio(write_sdfstudio(truth, base / "box", aabb=((-0.5, -2, 0), (1.5, 1, 3)))),
        "icl": read_icl(write_icl(truth, base / "icl")),
    }


@pytest.mark.parametrize("fmt", ["monosdf", "sdfstudio", "sdfstudio_box", "icl"])
def test_world_point_projects_to_same_pixel(truth, loaded, fmt):
    points = np.array([[1.9, 0.4, 0.2], [-1.2, 1.4, -0.3], [0.6, 0.3, -0.5], [-1.9, -1.0, 1.0]])
    expected = project(truth, points)
    assert np.allclose(project(loaded[fmt], points), expected, atol=1e-3)
    assert np.allclose(project_normalized(loaded[fmt], points), expected, atol=1e-3)
    c = loaded[fmt].c2w[:, :3, 3]
    assert np.all(np.abs(c) < 1), "cameras must lie inside the normalized cube"


@pytest.mark.parametrize("fmt", ["monosdf", "sdfstudio", "sdfstudio_box", "icl"])
def test_wall_prior_normal_rotated_to_world_matches_gt(loaded, fmt):
    scene = loaded[fmt]
    c2w = scene.c2w_world()
    for i in range(scene.num_images):
        hit, n_gt = trace(scene.K[i].astype(np.float64), c2w[i], W, H)
        on_wall = np.abs(np.abs(hit) - np.asarray(ROOM.room_half)).min(axis=1) < 1e-4
        n_world = scene.normals[i].reshape(-1, 3) @ c2w[i, :3, :3].T
        assert on_wall.sum() > 50
        assert np.allclose(n_world[on_wall], n_gt[on_wall], atol=1e-3)


def test_icl_gt_sim_convention_with_negative_fy(tmp_path):
    """Hand-written `.gt.sim` pose projected with the published K (fy = -480) in POV-Ray's mirrored
    world lands on the same pixel as the reader's OpenCV camera on the unmirrored point."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    th = 0.7
    Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(th) * Kx + (1 - np.cos(th)) * Kx @ Kx
    poses = [np.c_[R, [0.3, 1.2, -0.4]], np.c_[R.T, [-0.2, 1.0, 0.5]]]
    root = tmp_path / "lr_kt0"
    (root / "rgb").mkdir(parents=True)
    (root / "normal").mkdir()
    np.savetxt(root / "livingRoom0n.gt.sim", np.concatenate(poses), fmt="%.10f")
    import cv2

    for i in range(2):
        cv2.imwrite(str(root / "rgb" / f"{i}.png"), np.full((480, 640, 3), 128, np.uint8))
        n = np.zeros((3, 480, 640), np.float32)
        n[2] = 0.0  # camera-facing normal (0, 0, -1) encoded in [0, 1]
        n[:2] = 0.5
        np.save(root / "normal" / f"{i}.npy", n)
    scene = read_icl(root)
    for i, P in enumerate(poses):
        X_local = np.array([0.4, -0.3, 2.5])  # in front of the camera, above the optical axis (y up)
        p_pov = P[:, :3] @ X_local + P[:, 3]
        u = ICL_FX * X_local[0] / X_local[2] + ICL_CX
        v = ICL_FY * X_local[1] / X_local[2] + ICL_CY
        p_obj = p_pov * np.array([-1.0, 1.0, 1.0])  # living-room.obj = POV-Ray world mirrored in x
        w2c = np.linalg.inv(scene.c2w_world()[i])
        x = w2c[:3, :3] @ p_obj + w2c[:3, 3]
        pix = scene.K[i] @ x
        assert scene.K[i, 1, 1] > 0
        assert np.allclose(pix[:2] / pix[2], [u, v], atol=1e-3)
        assert np.linalg.det(scene.c2w_world()[i][:3, :3]) > 0


def test_icl_tum_trajectory_with_alignment(truth, tmp_path):
    """A `.gt.freiburg` file (TUM: t tx ty tz qx qy qz qw, OpenCV camera) plus pose_to_world recovers the cameras."""
    from scipy.spatial.transform import Rotation

    root = write_icl(truth, tmp_path / "lr_kt1", trajectory=1)
    align = np.eye(4)
    align[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    align[:3, 3] = [0.5, -1.0, 0.2]
    tum_c2w = np.linalg.inv(align) @ truth.c2w_world()
    q = Rotation.from_matrix(tum_c2w[:, :3, :3]).as_quat()  # x, y, z, w (TUM order)
    rows = np.c_[np.arange(truth.num_images), tum_c2w[:, :3, 3], q]
    np.savetxt(root / "livingRoom1.gt.freiburg", rows, fmt="%.10f", header="timestamp tx ty tz qx qy qz qw")
    scene = read_icl(root, pose_format="freiburg", pose_to_world=align.tolist())
    points = np.array([[1.9, 0.4, 0.2], [-1.2, 1.4, -0.3]])
    assert np.allclose(project(scene, points), project(truth, points), atol=1e-3)
