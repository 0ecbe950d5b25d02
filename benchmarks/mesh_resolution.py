"""F-score and extraction time against marching-cubes resolution, for one trained run.

    python benchmarks/mesh_resolution.py RUN_DIR --resolutions 160 256 320

Loads RUN_DIR/checkpoints/last.ckpt into the run's own config, extracts the mesh at each
resolution (normalized cube [-1, 1]^3, as `MeshExport` does), scores it against the synthetic
scene's GT with the visibility protocol and prints one JSON line per resolution.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from ncsdf.data.readers.monosdf import read_monosdf
from ncsdf.eval.cameras import cameras_from_scene
from ncsdf.eval.io import load_mesh
from ncsdf.eval.protocols import evaluate_meshes
from ncsdf.mesh.extract import extract_mesh, to_world
from ncsdf.utils.numerics import flush_denormals

from fscore_vs_time import scene_dir


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--resolutions", type=int, nargs="+", default=[160, 256])
    parser.add_argument("--threshold", type=float, default=0.05)
    args = parser.parse_args(argv)
    flush_denormals(True)
    cfg = OmegaConf.load(args.run / "config_resolved.yaml")
    system = instantiate(cfg.system)
    state = torch.load(args.run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    system.load_state_dict(state["state_dict"])
    system.eval()
    root = scene_dir(args.run)
    scene = read_monosdf(root, load_depth=False)
    cameras = cameras_from_scene(scene)
    gt = load_mesh(root / "gt_mesh.ply")
    for resolution in args.resolutions:
        start = time.perf_counter()
        with torch.no_grad():
            mesh = to_world(extract_mesh(system.geometry.sdf, resolution, progress=False), scene.scale_mat)
        seconds = time.perf_counter() - start
        m = evaluate_meshes(mesh, gt, "visibility", cameras, threshold=args.threshold).metrics
        print(json.dumps({"run": str(args.run), "resolution": resolution, "extract_s": round(seconds, 1),
                          "vertices": len(mesh.vertices),
                          **{k: round(float(m[k]), 4) for k in ("acc", "comp", "prec", "recall", "fscore")}}), flush=True)


if __name__ == "__main__":
    main()
