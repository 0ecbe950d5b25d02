"""`ncsdf-eval PRED GT`: score any mesh against a GT mesh under one of the evaluation protocols."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ncsdf.data.scene import SceneError
from ncsdf.eval.cameras import load_cameras
from ncsdf.eval.io import MeshEvalError, load_mesh
from ncsdf.eval.points import POINT_SETS
from ncsdf.eval.protocols import DEFAULT_POINTS, PROTOCOLS, EvalSettings
from ncsdf.eval.report import format_table
from ncsdf.eval.score import score_mesh_against


def build_parser() -> argparse.ArgumentParser:
    d = EvalSettings()
    p = argparse.ArgumentParser(prog="ncsdf-eval", description="Score a mesh against a GT mesh (acc, comp, prec, recall, F-score, Chamfer, NC).")
    p.add_argument("pred", type=Path, help="predicted mesh (metric world)")
    p.add_argument("gt", type=Path, help="ground-truth mesh (metric world)")
    p.add_argument("--scene", type=Path, help="scene folder with the evaluation cameras: ScanNet layout "
                   "(pose/*.txt, intrinsic/intrinsic_color.txt) or MonoSDF layout (cameras.npz)")
    p.add_argument("--protocol", choices=PROTOCOLS, default="none")
    p.add_argument("--points", choices=POINT_SETS, default=None,
                   help=f"point set (default per protocol: {DEFAULT_POINTS})")
    p.add_argument("--threshold", type=float, default=0.05, help="F-score threshold in metres")
    p.add_argument("--json", type=Path, help="write every metric, the protocol and its parameters here")
    p.add_argument("--vis", type=Path, help="folder for distance-coloured PLYs and the P/R/F plot")
    p.add_argument("--voxel-size", type=float, default=d.voxel_size, help="vertices down-sampling voxel (m)")
    p.add_argument("--num-points", type=int, default=d.num_surface_points, help="surface sample count")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--depth-tolerance", type=float, default=d.depth_tolerance, help="visibility depth test (m)")
    p.add_argument("--device", default=d.device, help="torch device for rendering / fusion (cpu, cuda)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = EvalSettings(protocol=args.protocol, threshold=args.threshold, points=args.points,
                                voxel_size=args.voxel_size, num_surface_points=args.num_points, seed=args.seed,
                                depth_tolerance=args.depth_tolerance, device=args.device)
        if args.protocol != "none" and args.scene is None:
            raise MeshEvalError(f"--protocol {args.protocol} needs --scene DIR (the evaluation cameras)")
        pred = load_mesh(args.pred, settings.pred_needs_faces())
        cameras = None
        if args.protocol != "none":
            cameras = load_cameras(args.scene, args.protocol, settings.frame_stride, settings.width, settings.height)
        identity = {"pred": str(args.pred), "gt": str(args.gt), "scene": str(args.scene) if args.scene else None}
        payload = score_mesh_against(pred, args.gt, cameras, settings, identity, out_dir=args.vis,
                                     json_path=args.json, write_pictures=args.vis is not None, label=args.pred.name)
    except (MeshEvalError, SceneError, ValueError) as exc:
        print(f"ncsdf-eval: error: {exc}", file=sys.stderr)
        return 2
    print(format_table(payload, args.pred.name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
