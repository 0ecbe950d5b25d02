"""Where a training step's time goes: render, losses, backward and Adam, in stage 1 and stage 2.

    python benchmarks/step_profile.py                 # the default config (synthetic room, quick schedule)
    python benchmarks/step_profile.py geometry=mlp nc=off --steps 10

A bare loop over the configured system and pixel sampler (no Lightning, no validation), so the
numbers are the model's own cost. Prints medians in ms per phase as JSON; stage 2 only with nc=on.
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

CONF = Path(__file__).resolve().parents[1] / "conf"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per stage")
    parser.add_argument("--warmup", type=int, default=3)
    args = parser.parse_args(argv)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=args.overrides)
    L.seed_everything(0, verbose=False)
    dm = instantiate(cfg.dataset, sampler=instantiate(cfg.sampler), rays_per_batch=cfg.schedule.rays_per_batch,
                     max_steps=cfg.schedule.max_steps)
    dm.setup("fit")
    system = instantiate(cfg.system)
    optimizer = torch.optim.Adam(system.parameter_groups(), lr=cfg.schedule.lr)
    step_for_sampler = cfg.schedule.max_steps // 2

    def step() -> tuple[float, float, float, float]:
        batch = dm.bank.rays(dm.sampler.sample(dm.rays_per_batch, step_for_sampler))
        t0 = time.perf_counter()
        out = system.render(batch["rays_o"], batch["rays_d"], training=True)
        t1 = time.perf_counter()
        losses = system.compute_losses(out, batch)
        t2 = time.perf_counter()
        optimizer.zero_grad()
        losses["total"].backward()
        t3 = time.perf_counter()
        optimizer.step()
        return t1 - t0, t2 - t1, t3 - t2, time.perf_counter() - t3

    stages = [1, 2] if hasattr(system, "set_stage") else [1]
    for stage in stages:
        if stage == 2:
            system.set_stage(2)
        for _ in range(args.warmup):
            step()
        times = [step() for _ in range(args.steps)]
        med = [statistics.median(t) * 1000 for t in zip(*times)]
        print(json.dumps({"stage": stage, "render_ms": round(med[0]), "losses_ms": round(med[1]),
                          "backward_ms": round(med[2]), "adam_ms": round(med[3]), "total_ms": round(sum(med)),
                          "threads": torch.get_num_threads(), "overrides": args.overrides}), flush=True)


if __name__ == "__main__":
    main()
