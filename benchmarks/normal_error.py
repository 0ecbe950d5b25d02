"""Mean angular error of rendered SDF normals against the synthetic room's GT normals.

    python benchmarks/normal_error.py RUN_DIR [RUN_DIR ...] [--every 4]

Loads each run's `config_resolved.yaml` and `checkpoints/last.ckpt`, renders the SDF normal of every
`--every`-th training view, and compares it with the generator's exact normals (`gt/*_normal.npy`)
and with the priors the run was trained on; for a normal-compensation run also the rendered
compensated normal N_comp against the priors (how much view-dependent bias f_n absorbed). Prints
one JSON line per run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf

from ncsdf.data.datamodule import PixelBank
from ncsdf.data.readers.monosdf import load_monosdf_normal


def angle_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    return torch.rad2deg(torch.acos((a * b).sum(-1).clamp(-1.0, 1.0)))


def evaluate_run(run_dir: Path, every: int) -> dict:
    cfg = OmegaConf.load(run_dir / "config_resolved.yaml")
    system = instantiate(cfg.system)
    state = torch.load(run_dir / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)["state_dict"]
    system.load_state_dict(state)
    system.eval()
    datamodule = instantiate(cfg.dataset, sampler=lambda scene: None)
    scene = datamodule.load_scene()
    bank = PixelBank(scene)
    errors: dict[str, list[torch.Tensor]] = {}
    pixels = scene.height * scene.width
    for i in range(0, scene.num_images, every):
        gt = torch.from_numpy(load_monosdf_normal(scene.root / "gt" / f"{i:06d}_normal.npy", scene.height, scene.width)).reshape(-1, 3)
        prior = bank.normal[i * pixels:(i + 1) * pixels]
        with torch.no_grad():
            maps = system.render_image(bank.image_rays(i))
        pairs = {"sdf_normal_vs_gt_deg": (maps["normal_sdf"], gt), "sdf_normal_vs_prior_deg": (maps["normal_sdf"], prior),
                 "prior_vs_gt_deg": (prior, gt)}
        if "normal_comp" in maps and getattr(system, "current_stage", 1) >= 2:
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
