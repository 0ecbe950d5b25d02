"""Speed of `ncsdf-eval` (protocol none): a 1M-vertex mesh against a 1M-vertex GT, both point sets.

Times the whole command path (read both PLYs, build point sets, KD-tree metrics) and prints the
median of a few repeats with the machine it ran on.  Usage: python benchmarks/eval_speed.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from ncsdf.eval.cli import main as eval_main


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--side", type=int, default=1000, help="vertices per side (1000 -> 1M vertices)")
    args = ap.parse_args()
    print(f"machine: {machine()}")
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
