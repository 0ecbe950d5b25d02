"""How much of the priors' error can f_n explain, given the true normals? (capacity check)

    python benchmarks/compensation_capacity.py [dataset=synthetic/room_unbiased] [--steps 1500] [--hidden 64]

Fits a fresh `NormalCompensation` alone, with the GT normal in place of the SDF normal (and zero
geometry features), to map (x, v, n_gt) onto the prior normals of every pixel of a scene with exact
GT geometry (`Scene.gt_normals` / `gt_depths`: the synthetic or the analytic room; any Hydra
`dataset=` override),
with the paper's normal loss. If the compensated GT normal gets much closer to the priors than the
GT normal itself, the priors' bias is a function f_n can learn; the step count says how fast. Runs
with and without the position input. Prints JSON lines.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from ncsdf.data.modules.base import PixelBank
from ncsdf.data.scene import Scene
from ncsdf.models.compensation import NormalCompensation
from ncsdf.render.rays import world_to_camera
from ncsdf.systems.losses import angle_deg, normal_loss

CONF = Path(__file__).resolve().parents[1] / "ncsdf" / "conf"


def pixel_samples(scene: Scene) -> tuple[torch.Tensor, ...]:
    """Surface points, view directions, GT and prior normals of every pixel (world, normalised frame)."""
    if scene.gt_normals is None or scene.gt_depths is None:
        raise SystemExit(f"error: scene {scene.name} has no exact GT normals and depths (synthetic and analytic rooms have)")
    bank = PixelBank(scene)
    scale = float(scene.scale_mat[0, 0])
    xs, ds, gts = [], [], []
    for i in range(scene.num_images):
        rays = bank.image_rays(i)
        z = torch.from_numpy(scene.gt_depths[i]).float().reshape(-1) / scale  # GT z-depth, normalised frame
        along_axis = world_to_camera(rays["rays_d"], rays["rotation"])[:, 2]  # z-depth = t * cos(angle to the axis)
        xs.append(rays["rays_o"] + rays["rays_d"] * (z / along_axis)[:, None])
        ds.append(rays["rays_d"])
        gt_cam = torch.from_numpy(scene.gt_normals[i])
        gts.append((rays["rotation"] @ gt_cam.reshape(-1, 3, 1).float())[..., 0])
    x, d, gt = torch.cat(xs), torch.cat(ds), torch.cat(gts)
    prior = (bank.c2w[:, None, :3, :3] @ bank.normal.reshape(scene.num_images, -1, 3, 1)).reshape(-1, 3)
    keep = torch.isfinite(x).all(-1) & (gt.norm(dim=-1) > 0.5)
    unit = torch.nn.functional.normalize
    return x[keep], d[keep], unit(gt[keep], dim=-1), unit(prior[keep], dim=-1)


def mean_angle(a: torch.Tensor, b: torch.Tensor) -> float:
    return float(angle_deg(a, b).mean())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides selecting the scene, e.g. dataset=analytic/tiny")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--hidden", type=int, default=64, help="f_n width (quick schedule: 64)")
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--batch", type=int, default=8192)
    args = parser.parse_intermixed_args(argv)
    torch.manual_seed(0)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=args.overrides)
    scene = instantiate(cfg.dataset).load_scene()
    x, d, gt, prior = pixel_samples(scene)
    probe = torch.arange(0, len(x), 7)
    print(json.dumps({"scene": scene.name, "pixels": len(x), "prior_vs_gt_deg": round(mean_angle(prior, gt), 2)}), flush=True)
    for use_position in (True, False):
        f_n = NormalCompensation(feature_dim=0, hidden_dim=args.hidden)
        opt = torch.optim.Adam(f_n.parameters(), lr=args.lr)
        start = time.perf_counter()
        for step in range(1, args.steps + 1):
            idx = torch.randint(0, len(x), (args.batch,))
            pos = x[idx] if use_position else torch.zeros_like(x[idx])
            loss = normal_loss(f_n(pos, d[idx], gt[idx], torch.zeros(len(idx), 0)), prior[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step in (100, 300, args.steps):
                with torch.no_grad():
                    pos = x[probe] if use_position else torch.zeros_like(x[probe])
                    comp = f_n(pos, d[probe], gt[probe], torch.zeros(len(probe), 0))
                print(json.dumps({"position_input": use_position, "step": step,
                                  "compensated_gt_vs_prior_deg": round(mean_angle(comp, prior[probe]), 2),
                                  "gt_vs_prior_deg": round(mean_angle(gt[probe], prior[probe]), 2),
                                  "seconds": round(time.perf_counter() - start, 1)}), flush=True)


if __name__ == "__main__":
    main()
