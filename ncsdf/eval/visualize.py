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


def line_plot(series: list[tuple[str, np.ndarray, np.ndarray, tuple[int, int, int]]], x_max: float, x_label: str,
              title: str, path: Path, x_tick_scale: float = 1.0, x_tick_format: str = "{:.0f}", markers: bool = False,
              vline: float | None = None, legend: str = "bottom-right", size: tuple[int, int] = (720, 480)) -> Path:
    """Lines of (x, y in [0, 1]) on a white grid with OpenCV (no matplotlib needed); writes a PNG."""
    w, h = size
    left, right, top, bottom = 70, 20, 40, 60
    img = np.full((h, w, 3), 255, np.uint8)
    x_max = max(float(x_max), 1e-9)

    def xy(x, y):
        return np.stack([left + (np.asarray(x) / x_max) * (w - left - right), top + (1 - np.asarray(y)) * (h - top - bottom)], -1)

    font = cv2.FONT_HERSHEY_SIMPLEX
    for k in range(6):  # grid and tick labels
        y = int(round(float(xy(0, k / 5)[1])))
        cv2.line(img, (left, y), (w - right, y), (225, 225, 225), 1)
        cv2.putText(img, f"{k / 5:.1f}", (left - 40, y + 5), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        x = int(round(float(xy(x_max * k / 5, 0)[0])))
        cv2.line(img, (x, top), (x, h - bottom), (225, 225, 225), 1)
        label = x_tick_format.format(x_max * k / 5 * x_tick_scale)
        cv2.putText(img, label, (x - 10, h - bottom + 20), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
    if vline is not None:
        x = int(round(float(xy(vline, 0)[0])))
        cv2.line(img, (x, top), (x, h - bottom), (150, 150, 150), 1, cv2.LINE_AA)
    cv2.putText(img, x_label, (w // 2 - 60, h - 15), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    for i, (label, xs, ys, color) in enumerate(series):
        pts = np.round(xy(xs, ys)).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, color, 2, cv2.LINE_AA)
        if markers:
            for p in pts:
                cv2.circle(img, (int(p[0]), int(p[1])), 3, color, -1, cv2.LINE_AA)
        if legend == "bottom-right":
            lx, ly = w - right - 150, h - bottom - 20 - 22 * (len(series) - 1 - i)
        else:
            lx, ly = left + 10, top + 20 + 22 * i
        cv2.line(img, (lx, ly - 4), (lx + 25, ly - 4), color, 2, cv2.LINE_AA)
        cv2.putText(img, label, (lx + 32, ly), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, title, (left, 25), font, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"{path}: could not write the plot")
    return path


def plot_pr_curve(curve: dict, threshold: float, path: Path, size: tuple[int, int] = (720, 480)) -> Path:
    """Precision, recall and F-score against threshold (x axis in cm)."""
    ts = curve["threshold"]
    series = [("precision", ts, curve["prec"], (200, 80, 0)), ("recall", ts, curve["recall"], (0, 140, 0)),
              ("F-score", ts, curve["fscore"], (0, 0, 220))]
    return line_plot(series, float(ts[-1]), "threshold (cm)", "precision / recall / F-score vs threshold", path,
                     x_tick_scale=100.0, vline=threshold, size=size)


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
