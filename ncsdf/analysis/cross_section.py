"""Horizontal cross-sections of reconstructed meshes against the GT mesh of the runs' scene.

    ncsdf-analyze cross-section RUN [RUN ...] --z 0.6 1.2 --out cross_section.png

One panel per height z (world z in metres; the synthetic room's floor is at z = 0): the GT section in black, each
run's mesh.ply in its own colour, 1 px = 1 cm, with a 1 m scale bar. Shows where walls bend or bulge and which thin
parts (legs, the lamp pole) are missing, which the F-score alone does not.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import trimesh

COLORS = [(0, 0, 230), (220, 90, 0), (0, 150, 0), (160, 0, 160)]  # BGR
PX_PER_M = 100
MARGIN_M = 0.25  # room around the GT mesh's footprint
LEGEND_PX = 40  # the strip under each panel with the scale bar and the heights


def draw_section(img: np.ndarray, mesh: trimesh.Trimesh, z: float, origin: np.ndarray, color, thickness: int) -> None:
    """Draw the mesh's section by the plane at height z into `img` (whose bottom-left corner is `origin`)."""
    segments = trimesh.intersections.mesh_plane(mesh, plane_normal=[0.0, 0.0, 1.0], plane_origin=[0.0, 0.0, z])
    if len(segments) == 0:
        return
    px = np.round((segments[:, :, :2] - origin) * PX_PER_M).astype(np.int32)  # (S, 2, 2)
    px[..., 1] = img.shape[0] - 1 - px[..., 1]  # y up
    cv2.polylines(img, list(px), False, color, thickness, cv2.LINE_AA)


def panel(gt: trimesh.Trimesh, preds: list[trimesh.Trimesh], names: list[str], z: float) -> np.ndarray:
    """One height's panel: the GT's footprint plus the margin at 1 px per cm, and a legend strip under it."""
    lo, hi = gt.bounds[0, :2] - MARGIN_M, gt.bounds[1, :2] + MARGIN_M
    w, h = (np.ceil((hi - lo) * PX_PER_M)).astype(int)
    img = np.full((h + LEGEND_PX, w, 3), 255, np.uint8)
    body = img[:h]
    draw_section(body, gt, z, lo, (0, 0, 0), 3)
    for i, mesh in enumerate(preds):
        draw_section(body, mesh, z, lo, COLORS[i % len(COLORS)], 1)
    cv2.line(img, (10, h + 25), (10 + PX_PER_M, h + 25), (0, 0, 0), 2)
    text = f"z = {z:.2f} m   1 m   GT black; " + ", ".join(f"{n}" for n in names)
    cv2.putText(img, text, (10 + PX_PER_M + 10, h + 30), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    x = 10
    for i, name in enumerate(names):  # colour key in the top-left corner
        cv2.putText(img, name, (x, 18 + 18 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.5, COLORS[i % len(COLORS)], 1, cv2.LINE_AA)
    return img


def cross_sections(gt: trimesh.Trimesh, preds: list[trimesh.Trimesh], names: list[str], heights: list[float]) -> np.ndarray:
    """The panels of all heights side by side (BGR image)."""
    return np.concatenate([panel(gt, preds, names, z) for z in heights], axis=1)


def write_image(path: Path, image: np.ndarray) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"{path}: could not write the picture")
    return path
