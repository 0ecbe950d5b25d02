"""ms per call of one bf16 hidden layer's product, `linear_kernel=native` against `onednn` (ncsdf/models/linear.py).

    python benchmarks/linear_speed.py [--rows 65536] [--width 256] [--repeats 15] [--relu]

The product x W^T + b of a (rows, width) bf16 input with width x width weights (fp32 parameters cast as autocast
casts them), as training runs it under the eikonal loss: the forward, the first backward with a graph (the SDF
gradient's pass, to x alone) and the second backward to x, the weight and the bias. Both kernels in one process,
alternating, with training's process settings (freed memory kept for reuse, subnormals flushed); prints medians
as JSON and whether the two computed the same bits. `--relu` times the layer with the ReLU after it (the colour
net's layers), which `onednn` runs inside the product.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parent))
from softplus_speed import three_passes  # the benchmarks folder is not a package

from ncsdf.models.linear import LINEAR_KERNELS, hidden_linear, takes_onednn_path
from ncsdf.utils.memory import keep_freed_memory
from ncsdf.utils.numerics import flush_denormals


def layer_passes(kernel: str, layer: nn.Linear, x: torch.Tensor, g1: torch.Tensor, g2: torch.Tensor, g3: torch.Tensor,
                 relu: bool = False):
    """`three_passes` of x -> hidden_linear(x, W, b) (with `relu`, its ReLU) with `kernel`, the second backward also
    to W and b."""
    forward = lambda x: hidden_linear(x, layer.weight, layer.bias, kernel, relu=relu)
    return three_passes(forward, x, g1, g2, g3, (layer.weight, layer.bias))


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rows", type=int, default=65536)
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--relu", action="store_true", help="the layer followed by a ReLU")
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
        layer_passes(kernel, layer, x, g1, g2, g3, args.relu)
        _, values[kernel] = layer_passes(kernel, layer, x, g1, g2, g3, args.relu)
    same_bits = all(torch.equal(a, b) for a, b in zip(values["native"], values["onednn"]))
    for _ in range(args.repeats):
        for kernel in LINEAR_KERNELS:
            times[kernel].append(layer_passes(kernel, layer, x, g1, g2, g3, args.relu)[0])
    rows = []
    for kernel, runs in times.items():
        med = [statistics.median(t) * 1000 for t in zip(*runs)]
        rows.append({"linear_kernel": kernel, "forward_ms": round(med[0], 1), "first_backward_ms": round(med[1], 1),
                     "second_backward_ms": round(med[2], 1), "total_ms": round(statistics.median(map(sum, runs)) * 1000, 1),
                     "onednn_path": takes_onednn_path(x, layer.weight, layer.bias, kernel), "same_bits": same_bits,
                     "rows": args.rows, "width": args.width, "relu": args.relu, "threads": torch.get_num_threads()})
        print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    main()
