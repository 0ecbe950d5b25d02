"""Mean angular error of rendered SDF normals against the scene's exact GT normals (synthetic or analytic room).

    python benchmarks/normal_error.py RUN_DIR [RUN_DIR ...] [--every 4]

Loads each run (`ncsdf.run_dir.load_run`), renders the SDF normal of every `--every`-th training
view, and compares it with the scene's exact normals (`Scene.gt_normals`)
and with the priors the run was trained on; for a normal-compensation run also the rendered
compensated normal N_comp against the priors (how much view-dependent bias f_n absorbed). Prints
one JSON line per run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from ncsdf.run_dir import load_run
from ncsdf.systems.losses import angle_deg
from ncsdf.systems.ncsdf import NCSDFSystem


def evaluate_run(run_dir: Path, every: int) -> dict:
    loaded = load_run(run_dir)
    system, scene = loaded.system, loaded.scene
    if scene.gt_normals is None:
        raise SystemExit(f"error: {run_dir}: scene {scene.name} has no exact GT normals (synthetic and analytic rooms have)")
    bank = loaded.datamodule.bank
    errors: dict[str, list[torch.Tensor]] = {}
    pixels = scene.height * scene.width
    compensated = isinstance(system, NCSDFSystem) and system.current_stage >= 2
    for i in range(0, scene.num_images, every):
        gt = torch.from_numpy(scene.gt_normals[i]).reshape(-1, 3)
        prior = bank.normal[i * pixels:(i + 1) * pixels]
        with torch.no_grad():
            maps = system.render_image(bank.image_rays(i))
        pairs = {"sdf_normal_vs_gt_deg": (maps["normal_sdf"], gt), "sdf_normal_vs_prior_deg": (maps["normal_sdf"], prior),
                 "prior_vs_gt_deg": (prior, gt)}
        if compensated:
            pairs["comp_normal_vs_prior_deg"] = (maps["normal_comp"], prior)
        for key, (a, b) in pairs.items():
            errors.setdefault(key, []).append(angle_deg(a, b))
    result: dict = {"run": str(run_dir), "views": len(errors["prior_vs_gt_deg"])}
    result.update({key: round(float(torch.cat(v).mean()), 2) for key, v in errors.items()})
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--every", type=int, default=4, help="use every n-th training view")
    args = parser.parse_args(argv)
    for run in args.runs:
        print(json.dumps(evaluate_run(run, args.every)), flush=True)


if __name__ == "__main__":
    main()
