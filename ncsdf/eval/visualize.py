"""Pictures of an evaluation: distance-coloured meshes (PLY) and a P/R/F-versus-threshold plot (PNG)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import trimesh

from ncsdf.eval.metrics import pr_curve
from ncsdf.eval.protocols import EvalResult

CULLED_RGB = (128, 128, 128)


def distance_colors(dist: np.ndarray, vmax: float) -> np.ndarray:
    """RGB uint8 (N,3) from the jet colour map over [0, vmax] (clipped): blue = close, red = far."""
    level = np.clip(np.nan_to_num(dist, nan=vmax, posinf=vmax) / vmax, 0, 1)
    bgr = cv2.applyColorMap(np.round(level * 255).astype(np.uint8)[:, None], cv2.COLORMAP_JET)[:, 0]
    return bgr[:, ::-1].copy()


def colored_mesh(mesh: trimesh.Trimesh, dist: np.ndarray, vmax: float, keep: np.ndarray | None) -> trimesh.Trimesh:
    """A copy of `mesh` with per-vertex colours by `dist`; vertices culled by the protocol are grey."""
    rgb = distance_colors(dist, vmax)
    if keep is not None:
        rgb[~keep] = CULLED_RGB
    rgba = np.concatenate([rgb, np.full((len(rgb), 1), 255, np.uint8)], 1)
    return trimesh.Trimesh(mesh.vertices, mesh.faces, vertex_colors=rgba, process=False)


def plot_pr_curve(curve: dict, threshold: float, path: Path, size: tuple[int, int] = (720, 480)) -> Path:
    """Draw precision, recall and F-score against threshold with OpenCV (no matplotlib needed)."""
    w, h = size
    left, right, top, bottom = 70, 20, 40, 60
    img = np.full((h, w, 3), 255, np.uint8)
    ts = curve["threshold"]
    tmax = float(ts[-1])

    def xy(t, val):
        return np.stack([left + (t / tmax) * (w - left - right), top + (1 - val) * (h - top - bottom)], -1)

    font = cv2.FONT_HERSHEY_SIMPLEX
    for k in range(6):  # grid and tick labels
        val = k / 5
        y = int(round(xy(0, val)[1]))
        cv2.line(img, (left, y), (w - right, y), (225, 225, 225), 1)
        cv2.putText(img, f"{val:.1f}", (left - 40, y + 5), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        t = tmax * k / 5
        x = int(round(xy(t, 0)[0]))
        cv2.line(img, (x, top), (x, h - bottom), (225, 225, 225), 1)
        cv2.putText(img, f"{t * 100:.0f}", (x - 10, h - bottom + 20), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    x = int(round(xy(threshold, 0)[0]))
    cv2.line(img, (x, top), (x, h - bottom), (150, 150, 150), 1, cv2.LINE_AA)
    cv2.putText(img, "threshold (cm)", (w // 2 - 60, h - 15), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    series = (("prec", "precision", (200, 80, 0)), ("recall", "recall", (0, 140, 0)), ("fscore", "F-score", (0, 0, 220)))
    for i, (key, label, color) in enumerate(series):
        pts = np.round(xy(ts, curve[key])).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, color, 2, cv2.LINE_AA)
        lx, ly = w - right - 150, h - bottom - 20 - 22 * (2 - i)
        cv2.line(img, (lx, ly - 4), (lx + 25, ly - 4), color, 2, cv2.LINE_AA)
        cv2.putText(img, label, (lx + 32, ly), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "precision / recall / F-score vs threshold", (left, 25), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"{path}: could not write the plot")
    return path


def write_pictures(result: EvalResult, out_dir: str | Path, prefix: str = "eval") -> dict[str, str]:
    """Write `<prefix>_pred_dist.ply`, `<prefix>_gt_dist.ply` and `<prefix>_prf.png`; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    thr = result.metrics["threshold"]
    d_pred_v, d_gt_v = result.vertex_distances()
    paths = {
        "pred_dist": out / f"{prefix}_pred_dist.ply",
        "gt_dist": out / f"{prefix}_gt_dist.ply",
        "prf_curve": out / f"{prefix}_prf.png",
    }
    colored_mesh(result.pred_mesh, d_pred_v, 2 * thr, result.pred_vertex_keep).export(paths["pred_dist"])
    colored_mesh(result.gt_mesh, d_gt_v, 2 * thr, result.gt_vertex_keep).export(paths["gt_dist"])
    plot_pr_curve(pr_curve(result.d_pred, result.d_gt, np.linspace(0, 4 * thr, 201)), thr, paths["prf_curve"])
    return {k: str(v) for k, v in paths.items()}
