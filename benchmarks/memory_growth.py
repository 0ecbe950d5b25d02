"""Resident memory of the training process, step by step: does a config's memory grow as it trains?

    python benchmarks/memory_growth.py --steps 60 hidden_precision=bf16
    ONEDNN_PRIMITIVE_CACHE_CAPACITY=8 python benchmarks/memory_growth.py --steps 60 hidden_precision=bf16

A bare loop over the configured system (stage 2 with nc=on) with a new batch each step, as training draws
them; prints the process's resident set size (Linux /proc) every `--every` steps as JSON lines.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import lightning as L
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from ncsdf.systems.ncsdf import NCSDFSystem
from ncsdf.train import apply_machine_settings

from ncsdf.config_dir import CONFIG_DIR as CONF


def resident_mb() -> float:
    """This process's resident set size in MiB (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--steps", type=int, default=60)
    parser.add_argument("--every", type=int, default=20)
    args = parser.parse_intermixed_args(argv)
    L.seed_everything(0, verbose=False)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=args.overrides)
    apply_machine_settings(cfg.machine)  # as training does
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    system = instantiate(cfg.system)
    if isinstance(system, NCSDFSystem):
        system.set_stage(2)
    optimizer = system.optimizer()
    total = cfg.schedule.max_steps
    rows, start = [], time.perf_counter()
    for step in range(args.steps + 1):
        batch = dm.training_batch(total // 4 + step, total)
        losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
        optimizer.zero_grad(set_to_none=True)
        system.backward(losses["total"])
        optimizer.step()
        if step % args.every == 0:
            rows.append({"step": step, "resident_mb": round(resident_mb()), "seconds": round(time.perf_counter() - start, 1),
                         "overrides": args.overrides, "onednn_cache": os.environ.get("ONEDNN_PRIMITIVE_CACHE_CAPACITY")})
            print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    main()
