"""F-score and extraction time against marching-cubes resolution, for one trained run.

    python benchmarks/mesh_resolution.py RUN_DIR --resolutions 160 256 320

Loads the run (config and last checkpoint), extracts the mesh at each resolution (normalized cube
[-1, 1]^3, as `MeshExport` does), scores it with the run's own evaluation protocol and prints one
JSON line per resolution.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from ncsdf.mesh.extract import extract_mesh, to_world
from ncsdf.run_dir import load_run
from ncsdf.utils.numerics import flush_denormals


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--resolutions", type=int, nargs="+", default=[160, 256])
    args = parser.parse_args(argv)
    flush_denormals(True)
    run = load_run(args.run)
    for resolution in args.resolutions:
        start = time.perf_counter()
        with torch.no_grad():
            mesh = to_world(extract_mesh(run.system.geometry.sdf, resolution, progress=False), run.scene.scale_mat)
        seconds = time.perf_counter() - start
        m = run.evaluate(mesh).metrics
        print(json.dumps({"run": str(args.run), "resolution": resolution, "extract_s": round(seconds, 1),
                          "vertices": len(mesh.vertices),
                          **{k: round(float(m[k]), 4) for k in ("acc", "comp", "prec", "recall", "fscore")}}), flush=True)


if __name__ == "__main__":
    main()
