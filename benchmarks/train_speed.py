"""Median milliseconds per training iteration (render + losses + backward + Adam step) and rays per second.

    python benchmarks/train_speed.py                       # the default method at the paper schedule, 1024 rays
    python benchmarks/train_speed.py geometry=mlp sampler=random nc=off upsampling=network --rays 512 --steps 4 --warmup 1   # equal work
    python benchmarks/train_speed.py --rows all hidden_precision=bf16                                    # every row
    python benchmarks/train_speed.py ... hidden_precision=bf16                  # the bf16 fast paths (on a GPU with bf16 the default)
    python benchmarks/train_speed.py ... compute=exact                          # the exact path (and the up-sampling from the network)

The equal-work comparison with NeuS's code needs `upsampling=network` (or `compute=exact`): the default
`upsampling=cached` skips the network's no-grad up-sampling passes, with a refresh every 20 steps that only
`mean_ms` over a multiple of 20 timed steps includes. Any Hydra override of ncsdf/conf/ is accepted; the dataset defaults to the tiny analytic room so the
number measures the model, not data loading. Prints the device, the config and the median.

A shared host's speed drifts (up to 2x within an hour on the 2-core CPUs measured), so each result also carries
`reference_gflops`: the rate of one 65536 x 256 by 256 x 256 product in the hidden layers' precision, timed just
before and just after the config's steps (medians of 10), and on Linux `cpu_steal_fraction`: the share of the
machine's CPU time that the hypervisor gave to other guests during the steps (/proc/stat's "steal"). Compare step
times across runs only with both in view. `step_ms` and `minor_page_faults` list each timed step: a process faults
its memory in over its first steps (~1 GB in the equal-work setting's second step), which makes them slower.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

try:
    import resource
except ImportError:  # not on Windows
    resource = None

import lightning as L
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from ncsdf.compute import resolve_config
from ncsdf.train import apply_machine_settings

from ncsdf.config_dir import CONFIG_DIR as CONF


def minor_page_faults() -> int | None:
    """The process's minor page faults so far (getrusage), or None where there is no `resource` module."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt if resource is not None else None


class StepTimer(L.Callback):
    """Wall time of each optimisation step, synchronised on CUDA, and the minor page faults within it: a step that
    still faults memory in (a process's first steps) is slower than the steady one."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.faults: list[int | None] = []
        self._start = 0.0
        self._faults: int | None = None

    def _sync(self, module) -> None:
        if module.device.type == "cuda":
            torch.cuda.synchronize(module.device)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self._sync(pl_module)
        self._faults = minor_page_faults()
        self._start = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        self._sync(pl_module)
        self.times.append(time.perf_counter() - self._start)
        now = minor_page_faults()
        self.faults.append(None if now is None or self._faults is None else now - self._faults)


def device_name() -> str:
    if torch.cuda.is_available():
        return torch.cuda.get_device_name(0)
    return f"{platform.processor() or platform.machine()} CPU, {torch.get_num_threads()} threads"


def reference_gflops(dtype: torch.dtype, device: torch.device, repeats: int = 10) -> float:
    """GFLOP/s of a 65536 x 256 by 256 x 256 product in `dtype` on `device`, median of `repeats` after two warm-ups:
    a yardstick of the host's speed at the moment (the hidden layers' products dominate the equal-work step)."""
    a = torch.randn(65536, 256, device=device).to(dtype)
    b = torch.randn(256, 256, device=device).to(dtype)
    times = []
    for i in range(repeats + 2):
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        start = time.perf_counter()
        a @ b
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        if i >= 2:
            times.append(time.perf_counter() - start)
    return round(2 * 65536 * 256 * 256 / statistics.median(times) / 1e9, 1)


def cpu_times() -> list[int] | None:
    """The machine's CPU time counters (the first line of /proc/stat, in clock ticks), or None where there is none."""
    try:
        with open("/proc/stat") as stat:
            return [int(v) for v in stat.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def steal_fraction(before: list[int] | None, after: list[int] | None) -> float | None:
    """The share of CPU time stolen by the hypervisor between two `cpu_times()` readings (counters: user, nice,
    system, idle, iowait, irq, softirq, steal, ...): on a crowded host every step slows without any change in code."""
    if before is None or after is None or len(before) < 8 or len(after) < 8:
        return None
    delta = [b - a for a, b in zip(before[:8], after[:8])]
    total = sum(delta)
    return round(delta[7] / total, 3) if total > 0 else None


ROWS = ("mlp_baseline", "grid_baseline", "hybrid", "mlp_ips", "hybrid_ips", "ours", "ours_paper")


def time_config(overrides: list[str], steps: int, warmup: int) -> dict:
    """Median step time of one config over `steps` timed steps after `warmup` untimed ones."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    resolve_config(cfg)  # report the precision that ran, not "auto"
    L.seed_everything(0, verbose=False)
    apply_machine_settings(cfg.machine)  # as training does: subnormal flushing, freed memory kept (lasts for the process)
    total = steps + warmup
    dm = instantiate(cfg.dataset)
    system = instantiate(cfg.system)
    timer = StepTimer()
    trainer = L.Trainer(
        max_steps=total, logger=False, enable_checkpointing=False, enable_progress_bar=False,
        enable_model_summary=False, limit_val_batches=0, callbacks=[timer], accelerator="auto", devices=1,
    )
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dtype = torch.bfloat16 if cfg.hidden_precision == "bf16" else torch.float32
    before = reference_gflops(dtype, device)
    if torch.cuda.is_available():
        torch.cuda.reset_peak_memory_stats()
    ticks = cpu_times()
    trainer.fit(system, datamodule=dm)
    steal = steal_fraction(ticks, cpu_times())
    peak = round(torch.cuda.max_memory_allocated() / 2**20) if torch.cuda.is_available() else None
    after = reference_gflops(dtype, device)
    ms = [t * 1000 for t in timer.times[warmup:]]
    median = statistics.median(ms)
    return {
        "device": device_name(),
        "overrides": overrides,
        "rays": cfg.schedule.rays_per_batch,
        "samples_per_ray": cfg.schedule.n_samples + cfg.schedule.n_importance,
        "hidden_precision": cfg.hidden_precision,
        "compute": system.compute.describe(),
        "upsampling": "network" if cfg.upsampling is None else
                      f"cached {cfg.upsampling.resolution}^3 every {cfg.upsampling.refresh_every} steps",
        "median_ms": round(median, 1),
        "mean_ms": round(statistics.mean(ms), 1),  # with the cache's refreshes (every k steps), the fair figure
        "min_ms": round(min(ms), 1),
        "max_ms": round(max(ms), 1),
        "rays_per_s": round(cfg.schedule.rays_per_batch / (median / 1000.0)),
        "steps": len(ms),
        "step_ms": [round(t, 1) for t in ms],  # in order: the median leaves out a first step that still faults
        "minor_page_faults": timer.faults[warmup:],
        "peak_memory_mb": peak,
        "reference_gflops": {"dtype": str(dtype).removeprefix("torch."), "before": before, "after": after},
        "cpu_steal_fraction": steal,
        "torch": torch.__version__,
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. geometry=hybrid")
    parser.add_argument("--steps", type=int, default=20, help="timed steps")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--rays", type=int, default=1024, help="rays per batch (paper: 1024)")
    parser.add_argument("--rows", default="", help="comma-separated ablation rows to time in turn (+row=ROW), or 'all'")
    parser.add_argument("--keep-going", action="store_true",
                        help="a config that fails prints a line with its error and the others still run; exit status 1")
    args = parser.parse_intermixed_args(argv)
    base = ["dataset=analytic/tiny", "schedule=paper", f"schedule.rays_per_batch={args.rays}"] + args.overrides
    rows = ROWS if args.rows == "all" else [r for r in args.rows.split(",") if r]
    configs = [base + [f"+row={row}"] for row in rows] or [base]
    results, failed = [], []
    for overrides in configs:
        try:
            results.append(time_config(overrides, args.steps, args.warmup))
        except Exception as error:
            if not args.keep_going:
                raise
            failed.append(overrides)
            results.append({"overrides": overrides, "error": f"{type(error).__name__}: {error}"})
        print(json.dumps(results[-1]), flush=True)
    if failed:
        raise SystemExit(f"train_speed.py: {len(failed)} of {len(configs)} configs failed: "
                         + "; ".join(" ".join(o) for o in failed))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
