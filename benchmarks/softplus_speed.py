"""ms per call of one Softplus(100) activation's three passes, as training runs them under the eikonal loss.

    python benchmarks/softplus_speed.py [--rows 65536] [--width 256] [--dtype bf16] [--repeats 15]
    python benchmarks/softplus_speed.py --layer     # a whole hidden layer: its product, bias and activation

One layer's activation, 65536 x 256 by default (512 rays x 128 samples through a 256-wide layer, the equal-work
step): the forward (h = softplus(z)), the first backward with a graph (the SDF gradient's g * s), and the
second backward that gives z's gradient through both (what `loss.backward()` does for the eikonal term).
Each `softplus` implementation in one process, alternating, with training's process settings (freed memory
kept for reuse, subnormals flushed); prints medians as JSON. Runs with any commit's `ncsdf` on `PYTHONPATH`,
so one implementation can be timed before and after a change of its kernels.

`--layer` times a whole hidden layer instead (its product with width x width weights and bias, under bf16
autocast with `--dtype bf16`, as the MLPs run it, then the activation), with the second backward to the layer's
input, weight and bias.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from torch import nn

from ncsdf.models.softplus import FusedSoftplus
from ncsdf.utils.memory import keep_freed_memory
from ncsdf.utils.numerics import flush_denormals

DTYPES = {"bf16": torch.bfloat16, "fp32": torch.float32}


def three_passes(forward, x0: torch.Tensor, g1: torch.Tensor, g2: torch.Tensor, g3: torch.Tensor,
                 params: tuple[torch.Tensor, ...] = ()) -> tuple[tuple[float, float, float], list[torch.Tensor]]:
    """(seconds of the forward, the first backward with a graph and the second backward to x and `params` of
    forward(x0); the tensors they computed: h, the first backward's gradient, the second's gradients)."""
    x = x0.detach().requires_grad_(True)
    t0 = time.perf_counter()
    h = forward(x)
    t1 = time.perf_counter()
    (dh,) = torch.autograd.grad(h, x, grad_outputs=g1, create_graph=True)
    t2 = time.perf_counter()
    grads = torch.autograd.grad([h, dh], [x, *params], grad_outputs=[g2, g3])
    return (t1 - t0, t2 - t1, time.perf_counter() - t2), [h, dh, *grads]


def hidden_layer(layer: nn.Linear, act: nn.Module):
    """x -> act(layer(x)), the layer under bf16 autocast for bf16 x (as the MLPs run their hidden layers)."""
    def forward(x: torch.Tensor) -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=x.dtype == torch.bfloat16):
            return act(layer(x))
    return forward


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=65536)
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="bf16")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--layer", action="store_true", help="time a whole hidden layer (product, bias, activation)")
    args = parser.parse_args(argv)
    keep_freed_memory()
    flush_denormals(True)
    torch.manual_seed(0)
    dtype = DTYPES[args.dtype]
    z, g1, g2, g3 = (torch.randn(args.rows, args.width) * scale for scale in (0.05, 1.0, 1.0, 1.0))
    z, g1, g2, g3 = (t.to(dtype) for t in (z, g1, g2, g3))
    impls = {"native": nn.Softplus(beta=100.0), "fused": FusedSoftplus(beta=100.0, compile=True)}
    if args.layer:
        layer = nn.Linear(args.width, args.width)
        passes = lambda act: three_passes(hidden_layer(layer, act), z, g1, g2, g3, (layer.weight, layer.bias))
    else:
        passes = lambda act: three_passes(act, z, g1, g2, g3)
    times: dict[str, list[tuple[float, float, float]]] = {name: [] for name in impls}
    for act in impls.values():  # warm-up: the fused kernels compile on their first calls
        passes(act)
        passes(act)
    for _ in range(args.repeats):
        for name, act in impls.items():
            times[name].append(passes(act)[0])
    rows = []
    for name, runs in times.items():
        med = [statistics.median(t) * 1000 for t in zip(*runs)]
        rows.append({"softplus": name, "forward_ms": round(med[0], 1), "first_backward_ms": round(med[1], 1),
                     "second_backward_ms": round(med[2], 1), "total_ms": round(statistics.median(map(sum, runs)) * 1000, 1),
                     "rows": args.rows, "width": args.width, "dtype": args.dtype, "layer": args.layer,
                     "threads": torch.get_num_threads()})
        print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    main()
