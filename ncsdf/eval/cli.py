"""`ncsdf-eval PRED GT`: score any mesh against a GT mesh under one of the evaluation protocols."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ncsdf.data.scene import SceneError
from ncsdf.eval.cameras import load_cameras
from ncsdf.eval.io import MeshEvalError, load_mesh
from ncsdf.eval.points import POINT_SETS
from ncsdf.eval.protocols import DEFAULT_POINTS, PROTOCOLS, EvalSettings, evaluate_meshes
from ncsdf.eval.report import format_table, write_json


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
    settings = EvalSettings(voxel_size=args.voxel_size, num_surface_points=args.num_points, seed=args.seed,
                            depth_tolerance=args.depth_tolerance, device=args.device)
    try:
        if args.protocol != "none" and args.scene is None:
            raise MeshEvalError(f"--protocol {args.protocol} needs --scene DIR (the evaluation cameras)")
        points = args.points or DEFAULT_POINTS[args.protocol]
        need_faces = points == "surface" or args.protocol != "none"
        pred = load_mesh(args.pred, need_faces)
        gt = load_mesh(args.gt, need_faces and args.protocol != "monosdf")
        cameras = None
        if args.protocol != "none":
            cameras = load_cameras(args.scene, args.protocol, settings.frame_stride, settings.width, settings.height)
        result = evaluate_meshes(pred, gt, args.protocol, cameras, points, args.threshold, settings,
                                 vertex_masks=args.vis is not None)
    except (MeshEvalError, SceneError, ValueError) as exc:
        print(f"ncsdf-eval: error: {exc}", file=sys.stderr)
        return 2
    print(format_table(result.metrics, args.pred.name))
    payload = {**result.to_json(), "pred": str(args.pred), "gt": str(args.gt),
               "scene": str(args.scene) if args.scene else None,
               "num_cameras": len(cameras) if cameras is not None else 0}
    if args.vis is not None:
        from ncsdf.eval.visualize import write_pictures

        payload["pictures"] = write_pictures(result, args.vis)
    if args.json is not None:
        write_json(payload, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
