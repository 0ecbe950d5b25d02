"""Recall and precision per region of a box-shaped room (synthetic or analytic): floor, ceiling, walls, objects.

    ncsdf-analyze regions RUN [RUN ...] [--threshold 0.05]

Scores each run's mesh.ply with the run's own evaluation protocol, then splits the (visible) GT points by region of
the box-shaped room (floor, ceiling, the four walls, everything else = objects); predicted points take the region
of their nearest GT point. Says which parts of the room the F-score is lost on. One JSON line per run.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ncsdf.analysis.checks import require_gt_mesh
from ncsdf.eval.io import load_mesh
from ncsdf.eval.protocols import evaluate_meshes
from ncsdf.eval.score import scene_cameras
from ncsdf.run_dir import MESH, load_run

REGIONS = ("floor", "ceiling", "wall", "object")


def region_labels(points: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float = 0.01) -> np.ndarray:
    """Region label of each point of the room shell (axis-aligned box lo..hi), else 'object'."""
    label = np.full(len(points), "object", dtype=object)
    on_wall = np.zeros(len(points), bool)
    for axis in (0, 1):
        on_wall |= (np.abs(points[:, axis] - lo[axis]) < tol) | (np.abs(points[:, axis] - hi[axis]) < tol)
    label[on_wall] = "wall"
    label[points[:, 2] < lo[2] + tol] = "floor"
    label[points[:, 2] > hi[2] - tol] = "ceiling"
    return label


def breakdown(run_dir: Path, threshold: float) -> dict:
    """The run's F-score and, per region, its share of the GT and predicted points, recall and precision."""
    run = load_run(run_dir, load_weights=False)
    settings = replace(run.eval_settings, threshold=threshold)
    gt = load_mesh(require_gt_mesh(run))
    result = evaluate_meshes(load_mesh(Path(run_dir) / MESH), gt, settings, scene_cameras(run.scene, settings))
    lo, hi = gt.bounds
    gt_pts, pred_pts = result.gt_points.points, result.pred_points.points
    gt_region = region_labels(gt_pts, lo, hi)
    pred_region = gt_region[cKDTree(gt_pts).query(pred_pts)[1]]
    out = {"run": str(run_dir), "fscore": round(float(result.metrics["fscore"]), 4)}
    for name in REGIONS:
        g, p = gt_region == name, pred_region == name
        out[name] = {
            "gt_share": round(float(g.mean()), 3),
            "recall": round(float(np.mean(result.d_gt[g] < threshold)), 3) if g.any() else None,
            "pred_share": round(float(p.mean()), 3),
            "precision": round(float(np.mean(result.d_pred[p] < threshold)), 3) if p.any() else None,
        }
    return out
