"""`ncsdf-eval`: JSON round trip, pictures, protocols from scene folders, clear errors."""

import json

import numpy as np
import pytest
import trimesh

from ncsdf.data.readers.monosdf import write_monosdf
from ncsdf.data.scene import Scene
from ncsdf.eval.cli import main


def plane(z: float, n: int = 51, size: float = 1.0) -> trimesh.Trimesh:
    x, y = np.meshgrid(np.linspace(-size / 2, size / 2, n), np.linspace(-size / 2, size / 2, n), indexing="ij")
    v = np.stack([x, y, np.full_like(x, z)], -1).reshape(-1, 3)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    return trimesh.Trimesh(v, np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]), process=False)


@pytest.fixture
def planes(tmp_path):
    pred, gt = tmp_path / "pred.ply", tmp_path / "gt.ply"
    plane(1.03).export(pred)
    plane(1.0).export(gt)
    return pred, gt


def test_json_round_trip(planes, tmp_path, capsys):
    pred, gt = planes
    out = tmp_path / "m.json"
    assert main([str(pred), str(gt), "--json", str(out)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:3] == ["mesh", "Acc", "Comp"] and table[1].split()[0] == "pred.ply"
    m = json.loads(out.read_text())
    assert m["acc"] == pytest.approx(0.03) and m["comp"] == pytest.approx(0.03)
    assert m["prec"] == m["recall"] == m["fscore"] == 1.0
    assert m["protocol"] == "none" and m["threshold"] == 0.05
    assert m["params"] == {"points": "vertices", "voxel_size": 0.02}
    assert main([str(pred), str(gt), "--threshold", "0.02", "--points", "surface", "--json", str(out)]) == 0
    m = json.loads(out.read_text())
    assert m["fscore"] == 0.0 and m["params"]["points"] == "surface" and m["params"]["num_surface_points"] == 200000


def test_pictures(planes, tmp_path):
    import cv2

    pred, gt = planes
    assert main([str(pred), str(gt), "--vis", str(tmp_path / "vis"), "--threshold", "0.06"]) == 0
    colored = trimesh.load(tmp_path / "vis" / "eval_pred_dist.ply", process=False)
    # 3 cm of a 12 cm colour range: every vertex gets the same jet colour for level 0.25.
    expect = cv2.applyColorMap(np.array([[64]], np.uint8), cv2.COLORMAP_JET)[0, 0, ::-1]
    np.testing.assert_array_equal(colored.visual.vertex_colors[:, :3], np.tile(expect, (len(colored.vertices), 1)))
    img = cv2.imread(str(tmp_path / "vis" / "eval_prf.png"))
    assert img is not None and img.shape == (480, 720, 3)
    assert (tmp_path / "vis" / "eval_gt_dist.ply").is_file()


def test_visibility_with_a_monosdf_scene(tmp_path):
    n, h, w = 2, 24, 32
    K = np.array([[20.0, 0, 15.5], [0, 20.0, 11.5], [0, 0, 1]])
    normals = np.zeros((n, h, w, 3), np.float32)
    normals[..., 2] = 1
    c2w = np.repeat(np.eye(4)[None], n, 0).astype(np.float32)
    c2w[1, 0, 3] = 0.1
    scene = Scene("s", np.full((n, h, w, 3), 0.5, np.float32), normals, np.repeat(K[None], n, 0).astype(np.float32),
                  c2w, np.eye(4))
    write_monosdf(scene, tmp_path / "scene")
    gt = trimesh.util.concatenate([plane(1.0, 41, 2.0), plane(1.5, 21, 0.3)])  # hidden patch behind the wall
    plane(1.0, 41, 2.0).export(tmp_path / "pred.ply")
    gt.export(tmp_path / "gt.ply")
    args = [str(tmp_path / "pred.ply"), str(tmp_path / "gt.ply"), "--scene", str(tmp_path / "scene"),
            "--protocol", "visibility", "--num-points", "50000", "--json", str(tmp_path / "m.json")]
    assert main(args) == 0
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["recall"] == 1.0 and m["prec"] == 1.0 and m["num_cameras"] == 2
    assert m["params"]["points"] == "surface" and m["params"]["depth_tolerance"] == 0.02


def test_errors_name_the_file_and_the_problem(planes, tmp_path, capsys):
    pred, gt = planes
    assert main([str(tmp_path / "nope.ply"), str(gt)]) == 2
    assert "nope.ply: mesh file does not exist" in capsys.readouterr().err
    (tmp_path / "junk.ply").write_text("not a mesh")
    assert main([str(tmp_path / "junk.ply"), str(gt)]) == 2
    assert "junk.ply: cannot be read" in capsys.readouterr().err
    trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)).export(tmp_path / "empty.ply")
    assert main([str(tmp_path / "empty.ply"), str(gt)]) == 2
    assert "empty.ply" in capsys.readouterr().err
    assert main([str(pred), str(gt), "--protocol", "monosdf"]) == 2
    assert "needs --scene" in capsys.readouterr().err
    assert main([str(pred), str(gt), "--protocol", "monosdf", "--scene", str(tmp_path)]) == 2
    assert "neither a ScanNet layout" in capsys.readouterr().err
