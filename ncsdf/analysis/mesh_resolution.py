"""F-score and extraction time against marching-cubes resolution, for one trained run.

    ncsdf-analyze mesh-resolution RUN --resolutions 160 256 320

Loads the run (config and last checkpoint), extracts the mesh at each resolution (normalized cube [-1, 1]^3, as
`MeshExport` does) and scores it with the run's own evaluation protocol: which resolution the F-score stops
gaining at, and what each one costs. One JSON line per resolution.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import torch
from tqdm import tqdm

from ncsdf.analysis.checks import require_gt_mesh
from ncsdf.mesh.extract import extract_mesh, to_world
from ncsdf.run_dir import load_run
from ncsdf.utils.numerics import flush_denormals

METRICS = ("acc", "comp", "prec", "recall", "fscore")


def resolution_rows(run_dir: Path, resolutions: list[int]) -> Iterator[dict]:
    """One row per resolution: extraction seconds, vertex count and the metrics of the extracted mesh."""
    flush_denormals(True)
    run = load_run(run_dir)
    require_gt_mesh(run)
    for resolution in tqdm(resolutions, desc="resolutions", leave=False, disable=None):
        start = time.perf_counter()
        with torch.no_grad():
            mesh = to_world(extract_mesh(run.system.geometry.sdf, resolution, progress=False), run.scene.scale_mat)
        seconds = time.perf_counter() - start
        m = run.evaluate(mesh).metrics
        yield {"run": str(run_dir), "resolution": resolution, "extract_s": round(seconds, 1),
               "vertices": len(mesh.vertices), **{k: round(float(m[k]), 4) for k in METRICS}}
