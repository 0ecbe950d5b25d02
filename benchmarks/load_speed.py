"""Load speed of a 500-frame 384x384 MonoSDF-format scene (target: <= 60 s and <= 4 GB RAM).

Writes the scene (random images, random unit normal priors, random depth priors) into a temp dir,
then loads it with `read_monosdf` in a fresh subprocess per repeat, so each peak RSS is the load's
own. Prints the median load time, the peak RSS and the machine.

    python benchmarks/load_speed.py [--frames 500] [--size 384] [--repeats 3] [--no-depth]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np


def write_scene(root: Path, frames: int, size: int, depth: bool, seed: int = 0) -> None:
    """Random MonoSDF-format frames and valid cameras (all cameras at the origin area, looking along z)."""
    root.mkdir(parents=True, exist_ok=True)
    K = np.array([[size * 0.8, 0, size / 2], [0, size * 0.8, size / 2], [0, 0, 1.0]])
    K4 = np.eye(4)
    K4[:3, :3] = K
    scale_mat = np.diag([3.0, 3.0, 3.0, 1.0])
    cams = {}
    for i in range(frames):
        c2w = np.eye(4)
        c2w[:3, 3] = [0.1 * np.cos(i), 0.1 * np.sin(i), 0.0]
        cams[f"world_mat_{i}"] = K4 @ np.linalg.inv(scale_mat @ c2w)
        cams[f"scale_mat_{i}"] = scale_mat
    np.savez(root / "cameras.npz", **cams)

    def one(i: int) -> None:
        rng = np.random.default_rng(seed + i)
        cv2.imwrite(str(root / f"{i:06d}_rgb.png"), rng.integers(0, 256, (size, size, 3), dtype=np.uint8))
        n = rng.normal(size=(3, size, size)).astype(np.float32)
        n /= np.linalg.norm(n, axis=0, keepdims=True)
        np.save(root / f"{i:06d}_normal.npy", n * 0.5 + 0.5)
        if depth:
            np.save(root / f"{i:06d}_depth.npy", rng.uniform(0.5, 4.0, (size, size)).astype(np.float32))

    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        list(pool.map(one, range(frames)))


def load_once(root: Path, depth: bool) -> dict:
    """Time one read_monosdf; report seconds and this process's peak RSS."""
    from ncsdf.data.readers.monosdf import read_monosdf

    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    scene = read_monosdf(root, load_depth=depth)
    seconds = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"seconds": seconds, "peak_rss_gb": rss / 1024**2, "rss_before_gb": rss0 / 1024**2,
            "frames": scene.num_images, "size": [scene.height, scene.width],
            "arrays_gb": (scene.images.nbytes + scene.normals.nbytes
                          + (scene.depths.nbytes if scene.depths is not None else 0)) / 1024**3}


def machine() -> str:
    cpu = platform.processor() or "cpu"
    try:
        cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        mem = next(int(l.split()[1]) for l in open("/proc/meminfo") if l.startswith("MemTotal")) / 1024**2
    except (OSError, StopIteration):
        mem = float("nan")
    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores ({cpu}), {mem:.0f} GB RAM, " \
           f"Python {platform.python_version()}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=500)
    p.add_argument("--size", type=int, default=384)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--no-depth", action="store_true", help="scene without depth priors")
    p.add_argument("--load-only", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    depth = not args.no_depth
    if args.load_only:
        print(json.dumps(load_once(args.load_only, depth)))
        return
    tmp = Path(tempfile.mkdtemp(prefix="ncsdf_load_speed_"))
    try:
        t0 = time.perf_counter()
        write_scene(tmp / "scene", args.frames, args.size, depth)
        print(f"wrote {args.frames} frames of {args.size}x{args.size} (depth={depth}) in "
              f"{time.perf_counter() - t0:.1f} s to {tmp}")
        runs = []
        for r in range(args.repeats):
            cmd = [sys.executable, __file__, "--load-only", str(tmp / "scene")] + (["--no-depth"] if not depth else [])
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            runs.append(json.loads(out.strip().splitlines()[-1]))
            print(f"repeat {r + 1}: {runs[-1]['seconds']:.2f} s, peak RSS {runs[-1]['peak_rss_gb']:.2f} GB")
        med = statistics.median(x["seconds"] for x in runs)
        peak = max(x["peak_rss_gb"] for x in runs)
        print(f"median load time: {med:.2f} s (target <= 60 s)")
        print(f"peak RSS:         {peak:.2f} GB (target <= 4 GB; scene arrays {runs[0]['arrays_gb']:.2f} GB, "
              f"interpreter + imports {runs[0]['rss_before_gb']:.2f} GB)")
        print(f"machine:          {machine()}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
