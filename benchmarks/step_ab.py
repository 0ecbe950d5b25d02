"""Two configs' training steps, alternated in one process: is B faster than A?

    python benchmarks/step_ab.py "hidden_precision=fp32" "hidden_precision=bf16"
    python benchmarks/step_ab.py "compute=exact upsampling=cached" "compute=fast" geometry=mlp nc=off --steps 16
    python benchmarks/step_ab.py "" "upsampling=network" dataset=analytic/tiny schedule=paper

This CPU's speed drifts between runs of a script (10-20% within minutes, up to 2x within an hour), more than
many of the levers measured, so two
separate `step_profile.py` runs rarely resolve them. Here both systems are built in one process (B with A's
weights where their parameters match), train on the same batch with the same jitter (one fixed batch, or
with `--fresh-batches` a new one each turn, as training draws them), and take turns step by step (A B, B A,
...), so drift hits both alike. Each step is render + losses + the system's backward + Adam.
Each turn first calls `prepare_step`, as training does (schedules; the up-sampling cache's refresh when due).
Prints the median ms of each (after `--warmup` turns), B / A, the means (the fair figure where work is done every
k steps: take --steps a multiple of k) and both last losses (equal when the switch
leaves the values bit-identical: both train from the same weights on the same batch). Positional arguments after the two quoted override lists apply to both.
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

from ncsdf.systems.ncsdf import NCSDFSystem
from ncsdf.train import apply_machine_settings

from ncsdf.config_dir import CONFIG_DIR as CONF


def build(overrides: list[str], weights: dict | None, stage: int):
    """(config, system, optimizer); with `weights`, the system takes every tensor of them that it has in the
    same shape, and the count of those is returned too (all of them for a switch that keeps the architecture)."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    torch.manual_seed(0)
    system = instantiate(cfg.system)
    shared = 0
    if weights is not None:
        own = system.state_dict()
        matching = {k: v for k, v in weights.items() if k in own and own[k].shape == v.shape}
        system.load_state_dict(matching, strict=False)
        shared = len(matching)
    if isinstance(system, NCSDFSystem):
        system.set_stage(stage)
    return cfg, system, system.optimizer(), shared


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", help="overrides of config A, space-separated, quoted")
    parser.add_argument("b", help="overrides of config B")
    parser.add_argument("common", nargs="*", help="overrides for both")
    parser.add_argument("--steps", type=int, default=12, help="timed turns per config")
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--stage", type=int, default=2, help="training stage with nc=on (2: f_n trained)")
    parser.add_argument("--fresh-batches", action="store_true",
                        help="draw a new batch every turn (both configs get the same one), as training does")
    args = parser.parse_intermixed_args(argv)
    L.seed_everything(0, verbose=False)
    a_over, b_over = args.a.split(), args.b.split()
    cfg, system_a, opt_a, _ = build(args.common + a_over, None, args.stage)
    cfg_b, system_b, opt_b, shared = build(args.common + b_over, system_a.state_dict(), args.stage)
    if cfg_b.dataset != cfg.dataset or cfg_b.schedule != cfg.schedule:
        raise SystemExit("step_ab.py: A and B must train on the same data and schedule; put dataset= and schedule "
                         "overrides in the common list, after the two quoted ones")
    if cfg_b.machine != cfg.machine:
        raise SystemExit("step_ab.py: the machine group's settings belong to the whole process and cannot "
                         "alternate within one; compare them with two runs of benchmarks/train_speed.py")
    apply_machine_settings(cfg.machine)
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    total = cfg.schedule.max_steps
    batch = dm.training_batch(total // 2, total)

    def step(system, optimizer, turn: int) -> tuple[float, float]:
        torch.manual_seed(1)  # the same stratified jitter for both
        start = time.perf_counter()
        system.prepare_step(total // 2 + turn, total)  # schedules; the up-sampling cache's refresh, when due
        losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
        optimizer.zero_grad(set_to_none=True)
        system.backward(losses["total"])
        optimizer.step()
        return time.perf_counter() - start, float(losses["total"])

    times: dict[str, list[float]] = {"a": [], "b": []}
    loss = {}
    for turn in range(args.warmup + args.steps):
        if args.fresh_batches:
            batch = dm.training_batch(total // 2 + turn, total)
        order = [("a", system_a, opt_a), ("b", system_b, opt_b)]
        for name, system, optimizer in order if turn % 2 == 0 else order[::-1]:
            seconds, loss[name] = step(system, optimizer, turn)
            if turn >= args.warmup:
                times[name].append(seconds)
    med = {k: statistics.median(v) * 1000 for k, v in times.items()}
    mean = {k: statistics.mean(v) * 1000 for k, v in times.items()}  # with work done every k steps, the fair figure
    print(json.dumps({"a": a_over, "b": b_over, "common": args.common, "a_ms": round(med["a"]), "b_ms": round(med["b"]),
                      "b_over_a": round(med["b"] / med["a"], 3),
                      "a_mean_ms": round(mean["a"]), "b_mean_ms": round(mean["b"]),
                      "b_over_a_mean": round(mean["b"] / mean["a"], 3), "a_loss_last": loss["a"], "b_loss_last": loss["b"],
                      "weights_shared": f"{shared}/{len(system_a.state_dict())}",
                      "steps": args.steps, "fresh_batches": args.fresh_batches, "threads": torch.get_num_threads(), "torch": torch.__version__}))


if __name__ == "__main__":
    main()
