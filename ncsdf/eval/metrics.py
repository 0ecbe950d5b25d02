"""Atlas-style mesh metrics from nearest-neighbour distances between two point sets."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ncsdf.eval.points import PointSet


def nearest(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each source point to its nearest target point, and that point's index."""
    if len(target) == 0:
        return np.full(len(source), np.inf), np.zeros(len(source), dtype=np.int64)
    tree = cKDTree(target, leafsize=32, balanced_tree=False, compact_nodes=False)
    dist, idx = tree.query(source, k=1, workers=-1)
    return dist, idx


def fscore(precision: float, recall: float) -> float:
    return 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0


def compute_metrics(pred: PointSet, gt: PointSet, threshold: float = 0.05) -> tuple[dict, np.ndarray, np.ndarray]:
    """acc, comp, prec, recall, fscore, chamfer and normal consistency.

    acc = mean distance pred -> GT, comp = mean GT -> pred, prec/recall = share of those distances
    strictly under `threshold`, chamfer = (acc + comp) / 2. Normal consistency is the mean absolute
    cosine between each point's normal and its nearest neighbour's, averaged over both directions
    (absolute, so a method's face orientation does not matter). Returns (metrics, d_pred, d_gt).
    """
    if len(pred) == 0 or len(gt) == 0:
        raise ValueError(f"cannot compute metrics: predicted set has {len(pred)} points, GT set has {len(gt)}")
    d_pred, i_pred = nearest(pred.points, gt.points)
    d_gt, i_gt = nearest(gt.points, pred.points)
    nc_pred = np.abs(np.einsum("ij,ij->i", pred.normals, gt.normals[i_pred]))
    nc_gt = np.abs(np.einsum("ij,ij->i", gt.normals, pred.normals[i_gt]))
    acc, comp = float(d_pred.mean()), float(d_gt.mean())
    prec, rec = float((d_pred < threshold).mean()), float((d_gt < threshold).mean())
    out = {
        "acc": acc,
        "comp": comp,
        "prec": prec,
        "recall": rec,
        "fscore": fscore(prec, rec),
        "chamfer": 0.5 * (acc + comp),
        "normal_consistency": float(0.5 * (nc_pred.mean() + nc_gt.mean())),
        "threshold": float(threshold),
        "num_pred_points": len(pred),
        "num_gt_points": len(gt),
    }
    return out, d_pred, d_gt


def pr_curve(d_pred: np.ndarray, d_gt: np.ndarray, thresholds: np.ndarray) -> dict[str, np.ndarray]:
    """Precision, recall and F-score at each threshold (strict `<`, as in compute_metrics)."""
    sp, sg = np.sort(d_pred), np.sort(d_gt)
    p = np.searchsorted(sp, thresholds, side="left") / max(len(sp), 1)
    r = np.searchsorted(sg, thresholds, side="left") / max(len(sg), 1)
    f = np.divide(2 * p * r, p + r, out=np.zeros_like(p, dtype=np.float64), where=(p + r) > 0)
    return {"threshold": np.asarray(thresholds, float), "prec": p, "recall": r, "fscore": f}
