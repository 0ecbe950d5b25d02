"""F-score against training time for runs that exported intermediate meshes.

    python launch.py callbacks.mesh_export.every_n_steps=250      # writes meshes/step_*.ply + .json
    python benchmarks/fscore_vs_time.py RUN_DIR [RUN_DIR ...] --out fscore_vs_time.png

Each mesh is scored against the scene's GT with the run's own evaluation protocol; the table (step, train seconds, Acc, Comp, Prec, Recall, F-score) is printed and written
as CSV next to the plot.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from ncsdf.eval.io import load_mesh
from ncsdf.eval.visualize import line_plot
from ncsdf.run_dir import exported_meshes, load_run

COLORS = [(200, 80, 0), (0, 140, 0), (0, 0, 220), (160, 0, 160), (0, 150, 150), (90, 90, 90)]


def score_run(run_dir: Path) -> list[dict]:
    """One row per exported mesh of the run, scored with the run's own evaluation protocol."""
    loaded = load_run(run_dir, load_weights=False)
    rows = []
    for info, ply in exported_meshes(run_dir):
        m = loaded.evaluate(load_mesh(ply)).metrics
        rows.append({"run": run_dir.name, "step": info["step"], "train_seconds": info["train_seconds"],
                     **{k: round(float(m[k]), 4) for k in ("acc", "comp", "prec", "recall", "fscore")}})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def plot(series: dict[str, list[dict]], path: Path) -> None:
    """F-score (y) against training minutes (x), one line per run."""
    lines = []
    for i, (name, rows) in enumerate(series.items()):
        rows = sorted(rows, key=lambda r: r["step"])
        lines.append((name, np.array([r["train_seconds"] / 60.0 for r in rows]), np.array([r["fscore"] for r in rows]),
                      COLORS[i % len(COLORS)]))
    x_max = max(float(xs.max()) for _, xs, _, _ in lines)
    line_plot(lines, x_max, "training time (min)", "F-score @ 5 cm vs training time", path,
              x_tick_format="{:.1f}", markers=True, legend="top-left")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, default=Path("fscore_vs_time.png"))
    args = parser.parse_args(argv)
    series = {run.name: score_run(run) for run in args.runs}
    plot(series, args.out)
    with args.out.with_suffix(".csv").open("w", newline="") as f:
        rows = [r for rs in series.values() for r in rs]
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
