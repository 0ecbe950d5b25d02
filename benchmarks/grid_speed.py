"""Micro-benchmark: ms per forward + eikonal backward (+ Adam step) of geometry models on CPU.

    python benchmarks/grid_speed.py [--points 32768] [--repeats 5]

32768 points = 512 rays x 64 samples (the quick schedule). Not a test; numbers go in the README.
"""

from __future__ import annotations

import argparse
import time

import torch

from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.grid import GridGeometry
from ncsdf.models.hybrid import HybridGeometry


def variants() -> dict[str, callable]:
    return {
        "mlp 8x256 (baseline)": lambda: MLPGeometry(),
        "grid dense 16-128 analytic": lambda: GridGeometry(max_resolution=128, log2_hashmap_size=22),
        "grid dense 16-128 numerical": lambda: GridGeometry(max_resolution=128, log2_hashmap_size=22, gradient="numerical"),
        "grid hash19 16-256 analytic": lambda: GridGeometry(max_resolution=256, log2_hashmap_size=19),
        "grid hash19 16-512 analytic": lambda: GridGeometry(max_resolution=512, log2_hashmap_size=19),
        "grid hash17 16-256 analytic": lambda: GridGeometry(max_resolution=256, log2_hashmap_size=17),
        "grid hash17 16-256 numerical": lambda: GridGeometry(max_resolution=256, log2_hashmap_size=17, gradient="numerical"),
        "hybrid 4x256 + hash17 16-256 analytic": lambda: HybridGeometry(max_resolution=256, log2_hashmap_size=17),
        "hybrid 4x128 + hash17 16-256 analytic": lambda: HybridGeometry(max_resolution=256, log2_hashmap_size=17, hidden_dim=128),
    }


def time_model(model: torch.nn.Module, n: int, repeats: int) -> tuple[float, float, float, float]:
    """(ms forward no-grad, ms forward+backward, ms Adam step, MB of parameters)."""
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    x = torch.rand(n, 3) * 1.8 - 0.9
    fb, st, nog = [], [], []
    for i in range(repeats + 1):
        t0 = time.perf_counter()
        with torch.no_grad():
            model.sdf(x)
        t1 = time.perf_counter()
        sdf, feat, grad = model.sdf_and_gradient(x, create_graph=True)
        loss = sdf.abs().mean() + feat.pow(2).mean() + ((grad.norm(dim=-1) - 1) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        t2 = time.perf_counter()
        opt.step()
        t3 = time.perf_counter()
        if i > 0:  # first run is warm-up
            nog.append(t1 - t0), fb.append(t2 - t1), st.append(t3 - t2)
    mb = sum(p.numel() for p in model.parameters()) * 4 / 2**20
    med = lambda v: 1000 * sorted(v)[len(v) // 2]
    return med(nog), med(fb), med(st), mb


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=32768)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", type=str, default="", help="substring filter on variant names")
    args = parser.parse_args()
    torch.manual_seed(0)
    print(f"threads={torch.get_num_threads()} points={args.points}")
    print(f"{'variant':42s} {'fwd(no grad)':>12s} {'fwd+bwd':>9s} {'adam':>7s} {'params MB':>10s}")
    for name, make in variants().items():
        if args.only and args.only not in name:
            continue
        nog, fb, st, mb = time_model(make(), args.points, args.repeats)
        print(f"{name:42s} {nog:10.1f}ms {fb:7.1f}ms {st:5.1f}ms {mb:10.1f}")


if __name__ == "__main__":
    main()
