"""Every `ncsdf-analyze` subcommand on one finished tiny run (tests/conftest.py: `finished_run`): real values in
range and the files written; bad input is one error line and exit status 2, and no output is overwritten."""

from __future__ import annotations

import csv
import math
import shutil

import cv2
import numpy as np
import pytest

from conftest import json_lines
from ncsdf import run_dir as rd
from ncsdf.analysis import cross_section
from ncsdf.analysis.cli import main
from ncsdf.eval.io import load_mesh

METRICS = ("acc", "comp", "prec", "recall", "fscore")


def analyze(capsys, *args) -> tuple[int, str, str]:
    """Run `ncsdf-analyze ARGS` in this process: (exit status, stdout, stderr)."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_normals_are_finite_angles_and_the_tiny_rooms_priors_are_exact(finished_run, capsys):
    code, out, _ = analyze(capsys, "normals", finished_run, "--every", 8)
    assert code == 0
    (row,) = json_lines(out)
    assert row["run"] == str(finished_run) and row["views"] == 2
    assert row["prior_vs_gt_deg"] < 0.05  # the tiny room's priors are exact (float32 acos)
    angles = [row[k] for k in ("sdf_normal_vs_gt_deg", "sdf_normal_vs_prior_deg", "comp_normal_vs_prior_deg")]
    assert all(math.isfinite(a) and 0.0 <= a <= 180.0 for a in angles)  # stage 2: the compensated normal too
    assert 0.0 < row["sdf_normal_vs_gt_deg"] < 90.0  # 4 steps from the sphere: off, but not upside down


def test_regions_split_the_fscore_by_floor_walls_and_objects(finished_run, capsys):
    code, out, _ = analyze(capsys, "regions", finished_run, "--threshold", 0.05)
    assert code == 0
    (row,) = json_lines(out)
    assert 0.0 <= row["fscore"] <= 1.0
    parts = [row[name] for name in ("floor", "ceiling", "wall", "object")]
    assert sum(p["gt_share"] for p in parts) == pytest.approx(1.0, abs=0.01)
    assert sum(p["pred_share"] for p in parts) == pytest.approx(1.0, abs=0.01)
    for part in parts:
        for key in ("recall", "precision"):
            assert part[key] is None or 0.0 <= part[key] <= 1.0
    assert row["floor"]["recall"] is not None and row["wall"]["recall"] is not None


def test_cross_section_draws_one_panel_per_height_and_refuses_to_overwrite(finished_run, tmp_path, capsys):
    gt = load_mesh(rd.load_run(finished_run, load_weights=False).scene.gt_mesh_path)
    middle = float(gt.bounds[:, 2].mean())
    out = tmp_path / "sections" / "c.png"
    code, printed, _ = analyze(capsys, "cross-section", finished_run, "--z", middle, middle + 0.1, "--out", out)
    assert code == 0 and f"wrote {out}" in printed
    image = cv2.imread(str(out))
    footprint = np.ceil((gt.bounds[1, :2] - gt.bounds[0, :2] + 2 * cross_section.MARGIN_M) * cross_section.PX_PER_M)
    width, height = footprint.astype(int)
    assert image.shape == (height + cross_section.LEGEND_PX, 2 * width, 3)  # 1 px per cm, two heights side by side
    body = image[:height, :width]
    assert (body.max(axis=-1) < 60).any()  # the GT's walls in black
    red = (body[..., 2] > 150) & (body[..., 0] < 100) & (body[..., 1] < 100)
    assert red.any()  # the run's section in its colour

    before = out.read_bytes()
    code, printed, err = analyze(capsys, "cross-section", finished_run, "--z", middle, "--out", out)
    assert code == 2 and printed == ""
    assert err.strip() == f"ncsdf-analyze cross-section: error: {out}: already exists; remove it or write elsewhere (--out)"
    assert out.read_bytes() == before


def test_fscore_vs_time_scores_every_exported_mesh(finished_run, tmp_path, capsys):
    out = tmp_path / "f.png"
    code, printed, _ = analyze(capsys, "fscore-vs-time", finished_run, "--out", out)
    assert code == 0
    rows = json_lines(printed)
    assert [r["step"] for r in rows] == [2, 4]  # the periodic export, then the final mesh.ply
    assert all(r["run"] == finished_run.name and r["train_seconds"] > 0 for r in rows)
    assert all(0.0 <= r[k] <= 1.0 for r in rows for k in ("prec", "recall", "fscore"))
    assert all(r["acc"] >= 0.0 and r["comp"] >= 0.0 for r in rows)
    assert cv2.imread(str(out)).shape == (480, 720, 3)
    with out.with_suffix(".csv").open() as f:
        table = list(csv.DictReader(f))
    assert [int(r["step"]) for r in table] == [2, 4]
    assert [float(r["fscore"]) for r in table] == [r["fscore"] for r in rows]


def test_mesh_resolution_reports_an_fscore_per_resolution(finished_run, capsys):
    code, out, _ = analyze(capsys, "mesh-resolution", finished_run, "--resolutions", 16, 24)
    assert code == 0
    rows = json_lines(out)
    assert [r["resolution"] for r in rows] == [16, 24]
    for r in rows:
        assert r["vertices"] > 0 and r["extract_s"] >= 0.0 and r["acc"] >= 0.0 and r["comp"] >= 0.0
        assert all(0.0 <= r[k] <= 1.0 for k in ("prec", "recall", "fscore"))


@pytest.mark.parametrize("command", ["normals", "regions", "cross-section", "fscore-vs-time", "mesh-resolution"])
def test_a_folder_that_is_not_a_run_is_one_error_line(command, tmp_path, capsys):
    writes = ["--out", tmp_path / "x.png"] if command in ("cross-section", "fscore-vs-time") else []
    code, out, err = analyze(capsys, command, tmp_path, *writes)
    assert code == 2 and out == ""
    assert err.strip() == (f"ncsdf-analyze {command}: error: {tmp_path / rd.CONFIG}: missing; {tmp_path} is not a run "
                           "directory written by launch.py")


def test_a_run_without_its_mesh_or_checkpoint_is_one_error_line(finished_run, tmp_path, capsys):
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    shutil.copy(finished_run / rd.CONFIG, unfinished / rd.CONFIG)
    code, out, err = analyze(capsys, "regions", unfinished)
    assert code == 2 and out == ""
    assert err.strip().startswith(f"ncsdf-analyze regions: error: {unfinished / rd.MESH}: missing; the run has no final mesh")
    code, _, err = analyze(capsys, "normals", finished_run, unfinished)  # checked before the first run's work
    assert code == 2 and err.strip().startswith(f"ncsdf-analyze normals: error: {rd.checkpoint_path(unfinished)}: missing")
    code, _, err = analyze(capsys, "fscore-vs-time", unfinished, "--out", tmp_path / "f.png")
    assert code == 2 and err.strip().startswith(f"ncsdf-analyze fscore-vs-time: error: {unfinished}: no exported meshes")
    assert not (tmp_path / "f.png").exists() and not (tmp_path / "f.csv").exists()
