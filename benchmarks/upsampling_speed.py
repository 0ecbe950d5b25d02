"""What the NeuS up-sampling costs per training step when it reads the network and when it reads the SDF cache.

    python benchmarks/upsampling_speed.py                       # the default config, fresh weights
    python benchmarks/upsampling_speed.py --run outputs/DATE/TIME   # a finished run's trained model and data
    python benchmarks/upsampling_speed.py upsampling.resolution=32 upsampling.refresh_every=40

In one process, turn by turn on fresh training batches: `hierarchical_z` reading the network, the same reading
the cache (`upsampling=cached`, ncsdf/render/sdf_cache.py), and the cache's refresh. Prints the medians and
the saving per step: network - cache - refresh / refresh_every. Both read the SDF where the configured sampling
does: at `schedule.up_sample_probes` depths per ray, or at the coarse samples where it is 0. The cache's settings
come from `upsampling.*` overrides (`upsampling=cached` is implied); without `--run` the other overrides choose
the config.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import lightning as L
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from ncsdf.render.rays import near_far_from_box
from ncsdf.render.volume import coarse_z, hierarchical_z, probe_depths
from ncsdf.run_dir import load_run
from ncsdf.train import apply_process_settings

CONF = Path(__file__).resolve().parents[1] / "ncsdf" / "conf"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--run", type=Path, help="a finished run: its trained model, config and data")
    parser.add_argument("--turns", type=int, default=12)
    parser.add_argument("--warmup", type=int, default=2)
    args = parser.parse_intermixed_args(argv)
    L.seed_everything(0, verbose=False)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=["upsampling=cached", *args.overrides])
    if args.run is not None:
        loaded = load_run(args.run)
        system, dm, total = loaded.system, loaded.datamodule, loaded.config.schedule.max_steps
    else:
        system, dm, total = instantiate(cfg.system), instantiate(cfg.dataset), cfg.schedule.max_steps
        dm.setup("fit")
    apply_process_settings(cfg)
    cache = instantiate(cfg.upsampling)  # the cache's settings from this command's config
    sampling = system.sampling
    times: dict[str, list[float]] = {"network": [], "cache": [], "refresh": []}
    for turn in range(args.warmup + args.turns):
        batch = dm.training_batch(total // 2 + turn, total)
        rays_o, rays_d = batch["rays_o"], batch["rays_d"]
        near, far = near_far_from_box(rays_o, rays_d, min_near=system.hparams.min_near)
        z = coarse_z(near, far, sampling.n_samples, perturb=True)
        probes = probe_depths(near, far, sampling, perturb=True)
        start = time.perf_counter()
        cache.refresh(system.geometry.sdf)
        refreshed = time.perf_counter()
        hierarchical_z(cache, rays_o, rays_d, z, sampling, probes)
        cached = time.perf_counter()
        hierarchical_z(system.geometry.sdf, rays_o, rays_d, z, sampling, probes)
        done = time.perf_counter()
        if turn >= args.warmup:
            times["refresh"].append(refreshed - start)
            times["cache"].append(cached - refreshed)
            times["network"].append(done - cached)
    med = {k: statistics.median(v) * 1000 for k, v in times.items()}
    saving = med["network"] - med["cache"] - med["refresh"] / cache.refresh_every
    print(json.dumps({"network_ms": round(med["network"], 1), "cache_ms": round(med["cache"], 1),
                      "refresh_ms": round(med["refresh"], 1), "refresh_every": cache.refresh_every,
                      "resolution": cache.resolution, "saving_per_step_ms": round(saving, 1),
                      "rays": int(rays_o.shape[0]), "samples": [sampling.n_samples, sampling.n_importance],
                      "probes": sampling.up_sample_probes,
                      "run": str(args.run) if args.run else None, "overrides": args.overrides,
                      "threads": torch.get_num_threads(), "torch": torch.__version__}))


if __name__ == "__main__":
    main()
