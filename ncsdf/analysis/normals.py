"""Mean angular error of rendered SDF normals against the scene's exact GT normals (synthetic or analytic room).

    ncsdf-analyze normals RUN [RUN ...] [--every 4]

Renders the SDF normal of every `every`-th training view of each run and compares it with the scene's exact
normals (`Scene.gt_normals`) and with the priors the run was trained on; for a normal-compensation run in stage 2
also the rendered compensated normal N_comp against the priors (how much view-dependent bias f_n absorbed).
Says whether the geometry's normals moved towards the truth or towards the priors' bias, which the F-score does
not. One JSON line per run.
"""

from __future__ import annotations

from pathlib import Path

import torch
from tqdm import tqdm

from ncsdf.analysis.checks import AnalysisError
from ncsdf.run_dir import CONFIG, load_run
from ncsdf.systems.losses import angle_deg
from ncsdf.systems.ncsdf import NCSDFSystem


def normal_errors(run_dir: Path, every: int) -> dict:
    """Mean angles (degrees) between rendered, prior and GT normals over every `every`-th training view."""
    loaded = load_run(run_dir)
    system, scene = loaded.system, loaded.scene
    if scene.gt_normals is None:
        raise AnalysisError(f"{Path(run_dir) / CONFIG}: scene {scene.name} has no exact GT normals "
                            "(the synthetic and analytic rooms have)")
    bank = loaded.datamodule.bank
    errors: dict[str, list[torch.Tensor]] = {}
    pixels = scene.height * scene.width
    compensated = isinstance(system, NCSDFSystem) and system.current_stage >= 2
    for i in tqdm(range(0, scene.num_images, every), desc=f"normals {Path(run_dir).name}", leave=False, disable=None):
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
