"""ms per call of one bf16 hidden layer's product, `linear_kernel=native` against `onednn` (ncsdf/models/linear.py).

    python benchmarks/linear_speed.py [--rows 65536] [--width 256] [--repeats 15]

The product x W^T + b of a (rows, width) bf16 input with width x width weights (fp32 parameters cast as autocast
casts them), as training runs it under the eikonal loss: the forward, the first backward with a graph (the SDF
gradient's pass, to x alone) and the second backward to x, the weight and the bias. Both kernels in one process,
alternating, with training's process settings (freed memory kept for reuse, subnormals flushed); prints medians
as JSON and whether the two computed the same bits.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
from torch import nn

from ncsdf.models.linear import LINEAR_KERNELS, hidden_linear, takes_onednn_path
from ncsdf.utils.memory import keep_freed_memory
from ncsdf.utils.numerics import flush_denormals


def three_passes(kernel: str, layer: nn.Linear, x0: torch.Tensor, g1: torch.Tensor, g2: torch.Tensor,
                 g3: torch.Tensor) -> tuple[tuple[float, float, float], list[torch.Tensor]]:
    """((forward, first backward, second backward) seconds, the tensors each pass computed)."""
    x = x0.detach().requires_grad_(True)
    t0 = time.perf_counter()
    z = hidden_linear(x, layer.weight, layer.bias, kernel)
    t1 = time.perf_counter()
    (dz,) = torch.autograd.grad(z, x, grad_outputs=g1, create_graph=True)
    t2 = time.perf_counter()
    grads = torch.autograd.grad([z, dz], [x, layer.weight, layer.bias], grad_outputs=[g2, g3])
    return (t1 - t0, t2 - t1, time.perf_counter() - t2), [z, dz, *grads]


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=65536)
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args(argv)
    keep_freed_memory()
    flush_denormals(True)
    torch.manual_seed(0)
    layer = nn.Linear(args.width, args.width)
    x, g1, g2 = (torch.randn(args.rows, args.width).bfloat16() for _ in range(3))
    g3 = torch.randn(args.rows, args.width).bfloat16()
    times: dict[str, list[tuple[float, float, float]]] = {k: [] for k in LINEAR_KERNELS}
    values = {}
    for kernel in LINEAR_KERNELS:  # warm-up (oneDNN builds its primitives on the first calls)
        three_passes(kernel, layer, x, g1, g2, g3)
        _, values[kernel] = three_passes(kernel, layer, x, g1, g2, g3)
    same_bits = all(torch.equal(a, b) for a, b in zip(values["native"], values["onednn"]))
    for _ in range(args.repeats):
        for kernel in LINEAR_KERNELS:
            times[kernel].append(three_passes(kernel, layer, x, g1, g2, g3)[0])
    rows = []
    for kernel, runs in times.items():
        med = [statistics.median(t) * 1000 for t in zip(*runs)]
        rows.append({"linear_kernel": kernel, "forward_ms": round(med[0], 1), "first_backward_ms": round(med[1], 1),
                     "second_backward_ms": round(med[2], 1), "total_ms": round(statistics.median(map(sum, runs)) * 1000, 1),
                     "onednn_path": takes_onednn_path(x, layer.weight, layer.bias, kernel), "same_bits": same_bits,
                     "rows": args.rows, "width": args.width, "threads": torch.get_num_threads()})
        print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    main()
