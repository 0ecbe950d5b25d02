"""Mesh extraction time, sparse (SDF only near the surface) against dense, on a finished run's model.

    python benchmarks/mesh_extraction.py RUN_DIR --resolution 512            # sparse only
    python benchmarks/mesh_extraction.py RUN_DIR --resolution 256 --dense    # and the dense grid, compared

Prints one JSON line per method: seconds (SDF grid and marching cubes), share of grid points
evaluated, vertices, the F-score under the run's own protocol, and with `--dense` the symmetric
Chamfer distance (metres, mean of both directions over vertices) between the two meshes.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from ncsdf.mesh.extract import evaluate_sdf_grid, marching_cubes_mesh, sparse_sdf_grid, to_world
from ncsdf.run_dir import load_run
from ncsdf.utils.numerics import flush_denormals


def chamfer(a: np.ndarray, b: np.ndarray) -> float:
    return 0.5 * float(cKDTree(b).query(a)[0].mean() + cKDTree(a).query(b)[0].mean())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--dense", action="store_true", help="also extract densely and compare")
    parser.add_argument("--chunk", type=int, default=65536)
    args = parser.parse_args(argv)
    flush_denormals(True)
    run = load_run(args.run)
    sdf = run.system.geometry.sdf
    meshes = {}
    methods = ["sparse", "dense"] if args.dense else ["sparse"]
    for method in methods:
        start = time.perf_counter()
        with torch.no_grad():
            if method == "sparse":
                grid, share = sparse_sdf_grid(sdf, args.resolution, chunk=args.chunk, progress=False)
            else:
                grid, share = evaluate_sdf_grid(sdf, args.resolution, chunk=args.chunk, progress=False), 1.0
        grid_s = time.perf_counter() - start
        mesh = to_world(marching_cubes_mesh(grid), run.scene.scale_mat)
        total_s = time.perf_counter() - start
        meshes[method] = mesh
        row = {"run": str(args.run), "method": method, "resolution": args.resolution, "grid_s": round(grid_s, 1),
               "total_s": round(total_s, 1), "evaluated_share": round(share, 4), "vertices": len(mesh.vertices),
               "fscore": round(float(run.evaluate(mesh).metrics["fscore"]), 4)}
        if method == "dense":
            row["chamfer_to_sparse_m"] = chamfer(np.asarray(mesh.vertices), np.asarray(meshes["sparse"].vertices))
            row["identical"] = bool(np.array_equal(mesh.vertices, meshes["sparse"].vertices))
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
