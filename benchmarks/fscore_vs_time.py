"""F-score against training time for runs that exported intermediate meshes.

    python launch.py callbacks.mesh_export.every_n_steps=250      # writes meshes/step_*.ply + .json
    python benchmarks/fscore_vs_time.py RUN_DIR [RUN_DIR ...] --out fscore_vs_time.png

Each mesh is scored against the scene's GT with the visibility protocol (the synthetic room's
protocol); the table (step, train seconds, Acc, Comp, Prec, Recall, F-score) is printed and written
as CSV next to the plot.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from ncsdf.eval.cameras import load_monosdf_cameras
from ncsdf.eval.io import load_mesh
from ncsdf.eval.protocols import evaluate_meshes
from ncsdf.eval.visualize import line_plot

COLORS = [(200, 80, 0), (0, 140, 0), (0, 0, 220), (160, 0, 160), (0, 150, 150), (90, 90, 90)]


def scene_dir(run_dir: Path) -> Path:
    """The synthetic scene folder a run trained on (from its resolved config)."""
    from ncsdf.data.synthetic.generate import ensure_scene
    from ncsdf.data.synthetic.params import SyntheticParams

    cfg = OmegaConf.load(run_dir / "config_resolved.yaml")
    params = SyntheticParams().with_updates(**dict(cfg.dataset.params))
    return ensure_scene(params, Path(cfg.dataset.cache_dir).expanduser(), progress=False)


def score_run(run_dir: Path, threshold: float) -> list[dict]:
    root = scene_dir(run_dir)
    cameras = load_monosdf_cameras(root)
    gt = load_mesh(root / "gt_mesh.ply")
    rows = []
    for ply in sorted(run_dir.glob("meshes/step_*.ply")) + [run_dir / "mesh.ply"]:
        info_path = ply.with_suffix(".json")
        if not ply.is_file() or not info_path.is_file():
            continue
        info = json.loads(info_path.read_text())
        if any(r["step"] == info["step"] for r in rows):
            continue  # mesh.ply of a run that also exported its last step under meshes/
        m = evaluate_meshes(load_mesh(ply), gt, "visibility", cameras, threshold=threshold).metrics
        rows.append({"run": run_dir.name, "step": info["step"], "train_seconds": info["train_seconds"],
                     **{k: round(float(m[k]), 4) for k in ("acc", "comp", "prec", "recall", "fscore")}})
        print(rows[-1], flush=True)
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
    parser.add_argument("--threshold", type=float, default=0.05)
    args = parser.parse_args(argv)
    series = {run.name: score_run(run, args.threshold) for run in args.runs}
    plot(series, args.out)
    with args.out.with_suffix(".csv").open("w", newline="") as f:
        rows = [r for rs in series.values() for r in rs]
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
