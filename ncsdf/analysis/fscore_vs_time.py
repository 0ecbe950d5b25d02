"""F-score against training time, for runs that exported intermediate meshes.

    python launch.py callbacks.mesh_export.every_n_steps=250      # writes meshes/step_*.ply + .json
    ncsdf-analyze fscore-vs-time RUN [RUN ...] --out fscore_vs_time.png

Scores each exported mesh against the scene's GT with the run's own evaluation protocol: how fast a method gets
good, which the final F-score alone does not say. The table (step, train seconds, Acc, Comp, Prec, Recall,
F-score) is printed as JSON lines and written as CSV next to the plot.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ncsdf.analysis.checks import require_gt_mesh
from ncsdf.eval.io import load_mesh
from ncsdf.eval.visualize import line_plot
from ncsdf.run_dir import exported_meshes, load_run

COLORS = [(200, 80, 0), (0, 140, 0), (0, 0, 220), (160, 0, 160), (0, 150, 150), (90, 90, 90)]
METRICS = ("acc", "comp", "prec", "recall", "fscore")


def score_run(run_dir: Path) -> Iterator[dict]:
    """One row per exported mesh of the run (in step order), scored with the run's own evaluation protocol."""
    run_dir = Path(run_dir)
    loaded = load_run(run_dir, load_weights=False)
    require_gt_mesh(loaded)
    for info, ply in tqdm(exported_meshes(run_dir), desc=f"meshes {run_dir.name}", leave=False, disable=None):
        m = loaded.evaluate(load_mesh(ply)).metrics
        row = {"run": run_dir.resolve().name, "step": info["step"], "train_seconds": info["train_seconds"],
               **{k: round(float(m[k]), 4) for k in METRICS}}
        yield row


def plot(series: dict[str, list[dict]], path: Path) -> Path:
    """F-score (y) against training minutes (x), one line per run."""
    lines = []
    for i, (name, rows) in enumerate(series.items()):
        rows = sorted(rows, key=lambda r: r["step"])
        lines.append((name, np.array([r["train_seconds"] / 60.0 for r in rows]), np.array([r["fscore"] for r in rows]),
                      COLORS[i % len(COLORS)]))
    x_max = max(float(xs.max()) for _, xs, _, _ in lines)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return line_plot(lines, x_max, "training time (min)", "F-score @ 5 cm vs training time", path,
                     x_tick_format="{:.1f}", markers=True, legend="top-left")


def write_csv(rows: list[dict], path: Path) -> Path:
    """The rows of every run as one CSV table."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("x", newline="") as f:  # "x": never over an existing file
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path
