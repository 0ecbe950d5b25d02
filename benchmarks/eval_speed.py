"""Speed of the evaluation: `ncsdf-eval` on large meshes, or a finished run's own evaluation.

    python benchmarks/eval_speed.py [--repeats 3]          # protocol none, 1M-vertex mesh against 1M-vertex GT
    python benchmarks/eval_speed.py --run RUN_DIR          # the run's `eval` config on its mesh.ply

The first times the whole command path (read both PLYs, build point sets, KD-tree metrics) for both point
sets; the second what a training run spends after writing its mesh (for the default run: the visibility
protocol's depth renders from every training camera, surface samples, metrics) and prints the F-score it
gives, which must equal the run's `metrics.json`. Medians of a few repeats, with the machine they ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh
from hydra.utils import instantiate

from ncsdf.eval.cli import main as eval_main
from ncsdf.eval.io import load_mesh
from ncsdf.run_dir import MESH, METRICS, load_run


def grid_mesh(n: int, size: float, offset: float, seed: int) -> trimesh.Trimesh:
    """An n x n vertex height field over size x size metres (a wavy floor), shifted up by `offset`."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n), indexing="ij")
    z = 0.2 * np.sin(x) * np.cos(0.7 * y) + offset + rng.normal(0, 0.002, x.shape)
    verts = np.stack([x, y, z], -1).reshape(-1, 3)
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return trimesh.Trimesh(verts, faces, process=False)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{cpu}, {cores} usable cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def time_run_evaluation(run_dir: Path, repeats: int) -> None:
    """The run's configured evaluation on its final mesh, as the MeshExport callback calls it."""
    run = load_run(run_dir, load_weights=False)
    evaluate = instantiate(run.config.eval)
    mesh = load_mesh(run_dir / MESH)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t = time.perf_counter()
            payload = evaluate(mesh, run.scene, Path(tmp), Path(tmp) / MESH)
            times.append(time.perf_counter() - t)
    recorded = json.loads((run_dir / METRICS).read_text()).get("fscore") if (run_dir / METRICS).is_file() else None
    print(json.dumps({"run": str(run_dir), "protocol": evaluate.settings.protocol, "faces": len(mesh.faces),
                      "median_s": round(statistics.median(times), 2), "times_s": [round(t, 2) for t in times],
                      "fscore": payload["fscore"], "fscore_in_metrics_json": recorded, "repeats": repeats}))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--side", type=int, default=1000, help="vertices per side (1000 -> 1M vertices)")
    ap.add_argument("--run", type=Path, default=None, help="a finished run directory: time its own evaluation")
    args = ap.parse_args(argv)
    print(f"machine: {machine()}")
    if args.run is not None:
        time_run_evaluation(args.run, args.repeats)
        return
    with tempfile.TemporaryDirectory() as tmp:
        pred, gt = Path(tmp) / "pred.ply", Path(tmp) / "gt.ply"
        grid_mesh(args.side, 20.0, 0.01, 0).export(pred)
        grid_mesh(args.side, 20.0, 0.0, 1).export(gt)
        print(f"meshes: {args.side ** 2} vertices, {2 * (args.side - 1) ** 2} faces each")
        for points in ("vertices", "surface"):
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                rc = eval_main([str(pred), str(gt), "--protocol", "none", "--points", points,
                                "--json", str(Path(tmp) / "m.json")])
                times.append(time.perf_counter() - t)
                assert rc == 0
            print(f"points={points}: median {statistics.median(times):.2f} s over {args.repeats} "
                  f"(min {min(times):.2f}, max {max(times):.2f})")


if __name__ == "__main__":
    main()
