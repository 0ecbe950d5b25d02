"""Is the SDF gradient cheaper in forward mode? Autograd's double backward against Jacobian propagation.

    python benchmarks/forward_gradient.py                       # the default geometry (hybrid, size=cpu)
    python benchmarks/forward_gradient.py geometry=mlp size=paper --points 8192
    python benchmarks/forward_gradient.py --threads 2 --repeats 5

The eikonal and normal losses need d sdf / dx and its derivatives with respect to the parameters. The
library computes it as autograd does (`Geometry.sdf_and_gradient`: a backward pass with create_graph,
then a double backward). The alternative timed here carries the 3-column Jacobian d h / dx through the
positional encoding, every Linear + Softplus and the grid's trilinear interpolation in the forward
pass, so the loss needs only a first-order backward (a lever the speed issue lists). Both compute
sdf, feature and gradient for the same points, then sdf^2 + feature^2 + eikonal, backward; the script
checks that both give the same gradient and parameter gradients, and prints the median ms of each,
alternating. MLP and hybrid geometries with Softplus, in fp32 (the exact path, not bf16).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from torch import nn

from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.grid_encoding import MultiResGrid, corner_weights
from ncsdf.models.hybrid import HybridGeometry

CONF = Path(__file__).resolve().parents[1] / "ncsdf" / "conf"


def encoding_jacobian(encoding, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The encoding [x, sin(2^k x), cos(2^k x)] and its Jacobian (N, 3, E); each channel depends on one coordinate."""
    scaled = x[:, None, :] * encoding.freqs[:, None]  # (N, F, 3)
    eye = torch.eye(3, dtype=x.dtype)
    d_sin = (torch.cos(scaled) * encoding.freqs[:, None])[:, None] * eye[None, :, None, :]  # (N, 3, F, 3)
    d_cos = (-torch.sin(scaled) * encoding.freqs[:, None])[:, None] * eye[None, :, None, :]
    jac = torch.cat([eye.expand(x.shape[0], 3, 3), d_sin.flatten(-2), d_cos.flatten(-2)], dim=-1)
    return encoding(x), jac


def linear_jacobian(layer: nn.Module, h: torch.Tensor, jac: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    weight = layer.weight  # weight norm: recomputed once per access
    out = nn.functional.linear(h, weight, layer.bias)
    return out, (jac.reshape(-1, jac.shape[-1]) @ weight.T).reshape(jac.shape[0], 3, -1)


def softplus_jacobian(z: torch.Tensor, jac: torch.Tensor, beta: float) -> tuple[torch.Tensor, torch.Tensor]:
    return nn.functional.softplus(z, beta), jac * torch.sigmoid(beta * z)[:, None, :]


def sdf_mlp_jacobian(mlp, encoded: torch.Tensor, enc_jac: torch.Tensor, beta: float):
    h, jac = encoded, enc_jac
    last = len(mlp.layers) - 1
    for i, layer in enumerate(mlp.layers):
        if i in mlp.skip_layers:
            h = torch.cat([h, encoded], dim=-1) / math.sqrt(2.0)
            jac = torch.cat([jac, enc_jac], dim=-1) / math.sqrt(2.0)
        h, jac = linear_jacobian(layer, h, jac)
        if i < last:
            h, jac = softplus_jacobian(h, jac, beta)
    return h, jac


def grid_jacobian(grid: MultiResGrid, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Trilinear features (N, L*C) and their Jacobian (N, 3, L*C) from one gather of the corners."""
    wa, rows = grid.cells(x)  # (N, L, 3, 2), (N, L, 8)
    sign = torch.tensor([-1.0, 1.0], dtype=x.dtype)
    d_wa = []
    for axis in range(3):  # d w / d frac_axis: that axis's factors [1 - f, f] become [-1, 1]
        d = wa.clone()
        d[..., axis, :] = sign
        d_wa.append(corner_weights(d))
    inside = (x.abs() < grid.bound).to(x.dtype)  # the clamp's derivative
    dfrac_dx = torch.tensor(grid.resolutions, dtype=x.dtype)[None, :, None] * 0.5 / grid.bound * inside[:, None, :]
    dw = torch.stack(d_wa, dim=-2) * dfrac_dx[..., None]  # (N, L, 3, 8)
    weights = torch.cat([corner_weights(wa)[..., None, :], dw], dim=-2).reshape(-1, 4, 8)
    n, levels, channels = x.shape[0], grid.num_levels, grid.features_per_level
    out = torch.bmm(weights, grid.corner_values(rows)).reshape(n, levels, 4, channels)
    return out[:, :, 0].reshape(n, levels * channels), out[:, :, 1:].permute(0, 2, 1, 3).reshape(n, 3, levels * channels)


def forward_mode(geometry: nn.Module, x: torch.Tensor, beta: float):
    """(sdf, feature, gradient) with the gradient carried through the forward pass."""
    mlp_geometry = geometry.smooth if isinstance(geometry, HybridGeometry) else geometry
    encoded, enc_jac = encoding_jacobian(mlp_geometry.encoding, x)
    out, jac = sdf_mlp_jacobian(mlp_geometry.mlp, encoded, enc_jac, beta)
    if not isinstance(geometry, HybridGeometry):
        return out[:, :1], out[:, 1:], jac[:, :, 0]
    grid_features, grid_jac = grid_jacobian(geometry.grid, x)
    h, jh = torch.cat([out, grid_features], dim=-1), torch.cat([jac, grid_jac], dim=-1)
    for module in geometry.decoder:
        if isinstance(module, nn.Linear):
            h, jh = linear_jacobian(module, h, jh)
        else:
            h, jh = softplus_jacobian(h, jh, beta)
    return out[:, :1] + h[:, :1], h[:, 1:], jac[:, :, 0] + jh[:, :, 0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("overrides", nargs="*")
    parser.add_argument("--points", type=int, default=16384, help="default: 512 rays x 32 samples (the quick schedule)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_intermixed_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        # the forward-mode code is fp32 with nn.Softplus: the exact path, whatever `auto` would choose here
        cfg = compose("config", overrides=["hidden_precision=fp32", "softplus=native"] + args.overrides)
    geometry = instantiate(cfg.geometry)
    if not isinstance(geometry, (MLPGeometry, HybridGeometry)):
        raise SystemExit(f"forward mode is written for the mlp and hybrid geometries, not {type(geometry).__name__}")
    with torch.no_grad():  # away from the initialisation, so the grid and decoder contribute
        for p in geometry.parameters():
            p.add_(torch.randn_like(p) * 0.01)
    beta = float(cfg.geometry.softplus_beta)
    x = (torch.rand(args.points, 3) * 2 - 1) * 0.9

    def step(mode: str):
        geometry.zero_grad()
        sdf, feature, grad = geometry.sdf_and_gradient(x) if mode == "autograd" else forward_mode(geometry, x, beta)
        loss = sdf.square().mean() + feature.square().mean() + ((grad.norm(dim=-1) - 1.0) ** 2).mean()
        loss.backward()
        return grad.detach(), [p.grad.clone() for p in geometry.parameters()]

    (g_a, p_a), (g_f, p_f) = step("autograd"), step("forward")
    agreement = {
        "gradient_max_abs_diff": (g_a - g_f).abs().max().item(),
        "gradient_max_abs": g_a.abs().max().item(),
        "parameter_grad_max_rel_diff": max(((a - f).norm() / (a.norm() + 1e-12)).item() for a, f in zip(p_a, p_f)),
    }
    times: dict[str, list[float]] = {"autograd": [], "forward": []}
    for _ in range(args.repeats):
        for mode, samples in times.items():
            start = time.perf_counter()
            step(mode)
            samples.append((time.perf_counter() - start) * 1000)
    medians = {mode: round(statistics.median(t)) for mode, t in times.items()}
    print(json.dumps({"geometry": type(geometry).__name__, "points": args.points, "threads": torch.get_num_threads(),
                      "median_ms": medians, "forward_over_autograd": round(medians["forward"] / medians["autograd"], 2),
                      **agreement}))


if __name__ == "__main__":
    main()
