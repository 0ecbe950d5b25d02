"""Where a training step's time goes: render, losses, backward and Adam, in stage 1 and stage 2.

    python benchmarks/step_profile.py                 # the default config (synthetic room, quick schedule)
    python benchmarks/step_profile.py geometry=mlp nc=off --steps 10
    python benchmarks/step_profile.py dataset=analytic/tiny     # any dataset
    python benchmarks/step_profile.py --run RUN_DIR [--keep-denormals] [--val-chunks 8192,2048]
    python benchmarks/step_profile.py --ops 20 dataset=analytic/tiny schedule=paper geometry=mlp nc=off ...   # op table
    python benchmarks/step_profile.py --count-ops dataset=analytic/tiny schedule=paper +row=ours   # ops per step
    python benchmarks/step_profile.py --matmul-floor dataset=analytic/tiny schedule=paper geometry=mlp ...   # matmul floor

A bare loop over the configured system and pixel sampler (no Lightning, no validation), so the
numbers are the model's own cost. Prints medians in ms per phase as JSON; stage 2 only with nc=on.
A freshly initialised model is faster than a trained one when subnormal floats are not flushed
(as training does by default): `--run` times a finished run's trained model with its own config,
`--keep-denormals` the unflushed arithmetic. `--count-ops` counts the ATen ops one step dispatches, forward and
backward: each op that computes is at least one kernel launch on a GPU, whose eager launch overhead bounds the
step there from below however fast the kernels run; view ops (views, transposes, detach) compute nothing. Under
the counter torch.compile'd kernels (the fused Softplus under bf16) run as eager ops, so count the
native paths. `--matmul-floor` records every matrix product of one step (dtype, shape, operand layout) and times
each one alone, as many times as the step calls it: the step cannot take less than that sum on this machine
(the products already use every thread), whatever is done about the rest of it.
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import statistics
import time
from pathlib import Path

import lightning as L
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torch.utils._python_dispatch import TorchDispatchMode

from ncsdf.run_dir import load_run
from ncsdf.systems.ncsdf import NCSDFSystem
from ncsdf.train import apply_machine_settings
from ncsdf.utils.numerics import flush_denormals

from ncsdf.config_dir import CONFIG_DIR as CONF


class OpCounter(TorchDispatchMode):
    """Counts the ATen ops dispatched below autograd (the forward's and the backward's): computing ops by name, and
    view ops (no data computed) apart."""

    def __init__(self) -> None:
        super().__init__()
        self.computing: collections.Counter[str] = collections.Counter()
        self.views = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func.is_view:
            self.views += 1
        else:
            self.computing[func.overloadpacket.__name__] += 1
        return func(*args, **(kwargs or {}))


# op -> positions of its two factors; oneDNN's linear (ncsdf/kernels/linear.py) takes x and the (out, in) weight
MATMULS = {"mm": (0, 1), "addmm": (1, 2), "bmm": (0, 1), "baddbmm": (1, 2), "_linear_pointwise": (0, 1)}
LINEAR = "_linear_pointwise"


class MatmulRecorder(TorchDispatchMode):
    """Records each matrix product dispatched below autograd (forward and backward): its op, dtype, the two
    factors' shapes and whether each is stored transposed (a product's speed depends on all of these)."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: collections.Counter[tuple] = collections.Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        name = func.overloadpacket.__name__
        if name in MATMULS:
            a, b = (args[i] for i in MATMULS[name])
            layout = tuple(t.dim() >= 2 and t.stride(-1) != 1 for t in (a, b))
            self.calls[(name, str(a.dtype).replace("torch.", ""), tuple(a.shape), tuple(b.shape), layout)] += 1
        return func(*args, **(kwargs or {}))


def _factor(shape: tuple[int, ...], transposed: bool, dtype: torch.dtype) -> torch.Tensor:
    if not transposed:
        return torch.randn(shape, dtype=dtype)
    return torch.randn(*shape[:-2], shape[-1], shape[-2], dtype=dtype).transpose(-1, -2)


def _linear(weight: torch.Tensor):
    """x -> oneDNN's linear of x with `weight` and a bias, as ncsdf/kernels/linear.py calls it."""
    bias = torch.zeros(weight.shape[0], dtype=weight.dtype)
    return lambda x, weight: torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")


def matmul_floor(calls: collections.Counter, repeats: int = 5) -> dict:
    """Each recorded product timed alone (median of `repeats`), times its count: ms and GFLOP by dtype."""
    ms: collections.Counter[str] = collections.Counter()
    flop: collections.Counter[str] = collections.Counter()
    for (name, dtype, a_shape, b_shape, layout), count in calls.items():
        a = _factor(a_shape, layout[0], getattr(torch, dtype))
        b = _factor(b_shape, layout[1], getattr(torch, dtype))
        product = _linear(b) if name == LINEAR else {"bmm": torch.bmm, "baddbmm": torch.bmm}.get(name, torch.mm)
        product(a, b)
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            product(a, b)
            samples.append(time.perf_counter() - start)
        ms[dtype] += statistics.median(samples) * 1000 * count
        batch = a_shape[0] if len(a_shape) == 3 else 1
        out_width = b_shape[0] if name == LINEAR else b_shape[-1]
        flop[dtype] += 2 * batch * a_shape[-2] * a_shape[-1] * out_width * count
    return {"matmul_floor_ms": round(sum(ms.values())), "ms_by_dtype": {k: round(v) for k, v in ms.items()},
            "gflop_by_dtype": {k: round(v / 1e9, 3) for k, v in flop.items()},
            "gflop_per_s_by_dtype": {k: round(flop[k] / 1e6 / ms[k]) for k in ms if ms[k] > 0},
            "products": sum(calls.values())}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--steps", type=int, default=10, help="timed steps per stage")
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--run", type=Path, help="time this finished run's trained model (its config; overrides are ignored)")
    parser.add_argument("--val-chunks", type=str, default="",
                        help="also time one whole validation view at these chunk sizes, e.g. 8192,2048")
    parser.add_argument("--keep-denormals", action="store_true", help="do not flush subnormal floats (training flushes them)")
    parser.add_argument("--ops", type=int, default=0,
                        help="also profile one more step per stage and print its N ops (by input shapes) with the most "
                             "self CPU time, with their call counts")
    parser.add_argument("--count-ops", action="store_true",
                        help="also count the ATen ops of one more step per stage (computing ops and view ops)")
    parser.add_argument("--matmul-floor", action="store_true",
                        help="also record the matrix products of one more step per stage and time each alone: the "
                             "step's floor on this machine")
    args = parser.parse_intermixed_args(argv)
    L.seed_everything(0, verbose=False)
    if args.run is not None:
        loaded = load_run(args.run)
        cfg, system, dm = loaded.config, loaded.system, loaded.datamodule
        system.train()
    else:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose("config", overrides=args.overrides)
        dm = instantiate(cfg.dataset)
        dm.setup("fit")
        system = instantiate(cfg.system)
    apply_machine_settings(cfg.machine)  # as training does (freed memory kept, threads); subnormals as --keep-denormals says:
    flush_denormals(not args.keep_denormals)
    optimizer = system.optimizer()  # training's own Adam (groups, lr, fused or not)
    total_steps = cfg.schedule.max_steps
    step_for_sampler = total_steps // 2

    counter = itertools.count(step_for_sampler)  # a training step number per timed step, for prepare_step

    def step() -> tuple[float, float, float, float]:
        batch = dm.training_batch(step_for_sampler, total_steps)
        t0 = time.perf_counter()
        system.prepare_step(next(counter), total_steps)  # schedules; the up-sampling cache's refresh, when due
        out = system.render(batch["rays_o"], batch["rays_d"], training=True)
        t1 = time.perf_counter()
        losses = system.compute_losses(out, batch)
        t2 = time.perf_counter()
        optimizer.zero_grad()
        system.backward(losses["total"])  # training's own backward (Lightning calls the same hook)
        t3 = time.perf_counter()
        optimizer.step()
        return t1 - t0, t2 - t1, t3 - t2, time.perf_counter() - t3

    two_stage = isinstance(system, NCSDFSystem)
    for stage in [1, 2] if two_stage else [1]:
        if two_stage:
            system.set_stage(stage)  # explicit: a loaded checkpoint may hold either stage
        for _ in range(args.warmup):
            step()
        times = [step() for _ in range(args.steps)]
        if args.ops:
            with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU], record_shapes=True) as prof:
                step()
            print(f"stage {stage}: one step, ops by self CPU time (the profiler slows the step)")
            print(prof.key_averages(group_by_input_shape=True).table(sort_by="self_cpu_time_total", row_limit=args.ops,
                                                                     max_name_column_width=28, max_shapes_column_width=60))
        if args.count_ops:
            counter_mode = OpCounter()
            with counter_mode:
                step()
            print(json.dumps({"stage": stage, "computing_ops": sum(counter_mode.computing.values()),
                              "view_ops": counter_mode.views, "most_called": dict(counter_mode.computing.most_common(10)),
                              "overrides": args.overrides}), flush=True)
        if args.matmul_floor:
            recorder = MatmulRecorder()
            with recorder:
                step()
            print(json.dumps({"stage": stage, **matmul_floor(recorder.calls), "threads": torch.get_num_threads(),
                              "overrides": args.overrides}), flush=True)
        med = [statistics.median(t) * 1000 for t in zip(*times)]
        print(json.dumps({"stage": stage, "render_ms": round(med[0]), "losses_ms": round(med[1]),
                          "backward_ms": round(med[2]), "adam_ms": round(med[3]), "total_ms": round(sum(med)),
                          "threads": torch.get_num_threads(), "flush_denormals": not args.keep_denormals,
                          "run": str(args.run) if args.run else None, "overrides": args.overrides}), flush=True)

    view = dm.bank.image_rays(0)
    chunks = [int(c) for c in args.val_chunks.split(",") if c]
    if chunks:  # one untimed render first: the first whole-image render of a process pays a warm-up
        system.hparams.val_chunk = chunks[0]
        with torch.no_grad():
            system.render_image(view)
    for chunk in chunks:
        system.hparams.val_chunk = chunk
        start = time.perf_counter()
        with torch.no_grad():
            system.render_image(view)
        print(json.dumps({"validation_view_s": round(time.perf_counter() - start, 2), "val_chunk": chunk,
                          "pixels": int(view["rays_o"].shape[0]), "flush_denormals": not args.keep_denormals}), flush=True)


if __name__ == "__main__":
    main()
