"""Median milliseconds per training iteration (render + losses + backward + Adam step).

    python benchmarks/train_speed.py                       # MLP baseline, 1024 rays (paper batch)
    python benchmarks/train_speed.py geometry=hybrid sampler=ips --steps 30

Any Hydra override of conf/ is accepted; the dataset defaults to the tiny analytic room so the
number measures the model, not data loading. Prints the device, the config and the median.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import lightning as L
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

CONF = Path(__file__).resolve().parents[1] / "conf"


class StepTimer(L.Callback):
    """Wall time of each optimisation step, synchronised on CUDA."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self._start = 0.0

    def _sync(self, module) -> None:
        if module.device.type == "cuda":
            torch.cuda.synchronize(module.device)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self._sync(pl_module)
        self._start = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self._sync(pl_module)
        self.times.append(time.perf_counter() - self._start)


def device_name() -> str:
    if torch.cuda.is_available():
        return torch.cuda.get_device_name(0)
    return f"{platform.processor() or platform.machine()} CPU, {torch.get_num_threads()} threads"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. geometry=hybrid")
    parser.add_argument("--steps", type=int, default=20, help="timed steps")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--rays", type=int, default=1024, help="rays per batch (paper: 1024)")
    args = parser.parse_args(argv)
    overrides = ["dataset=analytic/tiny", "schedule=paper", f"schedule.rays_per_batch={args.rays}"] + args.overrides
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    L.seed_everything(0, verbose=False)
    total = args.steps + args.warmup
    dm = instantiate(cfg.dataset)
    system = instantiate(cfg.system)
    timer = StepTimer()
    trainer = L.Trainer(
        max_steps=total, logger=False, enable_checkpointing=False, enable_progress_bar=False,
        enable_model_summary=False, limit_val_batches=0, callbacks=[timer], accelerator="auto", devices=1,
    )
    trainer.fit(system, datamodule=dm)
    ms = [t * 1000 for t in timer.times[args.warmup:]]
    result = {
        "device": device_name(),
        "overrides": overrides,
        "rays": args.rays,
        "samples_per_ray": cfg.schedule.n_samples + cfg.schedule.n_importance,
        "median_ms": statistics.median(ms),
        "min_ms": min(ms),
        "max_ms": max(ms),
        "steps": len(ms),
        "torch": torch.__version__,
    }
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
