"""Horizontal cross-sections of reconstructed meshes against the GT mesh of the run's scene.

    python benchmarks/cross_section.py RUN_DIR [RUN_DIR ...] --z 0.6 1.2 --out docs/cross_section.png

One panel per height z (world z in metres; the synthetic room's floor is at z = 0): the GT section in black, each run's `mesh.ply` in
its own colour, 1 px = 1 cm, with a 1 m scale bar. Shows where walls bend or bulge and which thin
parts (legs, the lamp pole) are missing, which the F-score alone does not.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import trimesh

from ncsdf.run_dir import MESH, load_run

COLORS = [(0, 0, 230), (220, 90, 0), (0, 150, 0), (160, 0, 160)]  # BGR
PX_PER_M = 100


def draw_section(img: np.ndarray, mesh: trimesh.Trimesh, z: float, origin: np.ndarray, color, thickness: int) -> None:
    segments = trimesh.intersections.mesh_plane(mesh, plane_normal=[0.0, 0.0, 1.0], plane_origin=[0.0, 0.0, z])
    if len(segments) == 0:
        return
    px = np.round((segments[:, :, :2] - origin) * PX_PER_M).astype(np.int32)  # (S, 2, 2)
    px[..., 1] = img.shape[0] - 1 - px[..., 1]  # y up
    cv2.polylines(img, list(px), False, color, thickness, cv2.LINE_AA)


def panel(gt: trimesh.Trimesh, preds: list[trimesh.Trimesh], names: list[str], z: float) -> np.ndarray:
    lo, hi = gt.bounds[0, :2] - 0.25, gt.bounds[1, :2] + 0.25
    w, h = (np.ceil((hi - lo) * PX_PER_M)).astype(int)
    img = np.full((h + 40, w, 3), 255, np.uint8)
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--z", nargs="+", type=float, default=[0.6, 1.2], help="section heights in metres")
    parser.add_argument("--names", nargs="*", help="legend names (default: run folder names)")
    parser.add_argument("--out", type=Path, default=Path("cross_section.png"))
    args = parser.parse_args(argv)
    if len(args.runs) > len(COLORS):
        parser.error(f"at most {len(COLORS)} runs per picture")
    missing = [str(r) for r in args.runs if not (r / MESH).is_file()]
    if missing:
        parser.error(f"no {MESH} in " + ", ".join(missing))
    gt = trimesh.load(load_run(args.runs[0], load_weights=False).scene.gt_mesh_path, force="mesh")
    preds = [trimesh.load(r / MESH, force="mesh") for r in args.runs]
    names = args.names or [r.name for r in args.runs]
    panels = [panel(gt, preds, names, z) for z in args.z]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), np.concatenate(panels, axis=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
