"""How far one training step's parameter gradients are from the exact path's, for each of several configs.

    python benchmarks/gradient_error.py --config "hidden_precision=bf16 softplus=fused" \
        --config "hidden_precision=bf16 softplus=native" +row=mlp_baseline --checkpoint RUN_DIR/checkpoints/last.ckpt

Each `--config` is one config's overrides (quoted, space-separated); the positional overrides are common to all.
The reference is the same config
with `compute=exact` (fp32, nn.Softplus, ...). Every config gets the same weights (`--checkpoint`: a trained
model, whose saturated and curved activations a fresh one lacks; without it, the seed-0 initialisation), the
same batch and the same stratified jitter, and takes one step's forward, losses and backward (training's own).
Prints, per config, the relative error ||g - g_exact|| / ||g_exact|| of each parameter tensor and over the
geometry's and the colour net's parameters together, as JSON. The error of a fast path against the exact one is
the measure here; whether a difference in it matters is for the F-score over seeds to say. `compute=exact` up-samples
from the network: a config with the default cached up-sampling also differs from it in where its samples go, so
give `upsampling=network` among the common overrides to compare the arithmetic alone (docs/results.md, "The bias
inside the Softplus kernel").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate

sys.path.insert(0, str(Path(__file__).resolve().parent))
import step_ab  # the benchmarks folder is not a package

from ncsdf.train import apply_process_settings
from ncsdf.utils.numerics import flush_denormals


def gradients(overrides: list[str], state: dict | None, stage: int) -> dict[str, torch.Tensor]:
    """One training step's parameter gradients under `overrides`, from `state`'s weights (all of them)."""
    cfg, system, _, shared = step_ab.build(overrides, state, stage)  # config, seed-0 system, weights, stage
    if state is not None and shared != len(state):
        raise SystemExit(f"gradient_error.py: the checkpoint's weights fit {shared} of its {len(state)} tensors in "
                         f"the config {' '.join(overrides)}; give the overrides of the run that wrote it")
    apply_process_settings(cfg)
    flush_denormals(True)
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    total = cfg.schedule.max_steps
    batch = dm.training_batch(total // 2, total)
    torch.manual_seed(1)  # the same stratified jitter for every config
    system.prepare_step(total // 2, total)
    losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
    system.backward(losses["total"])
    return {name: p.grad.detach().double().clone() for name, p in system.named_parameters() if p.grad is not None}


def relative(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    """||a - b|| / ||b|| over the tensors together."""
    num = sum(float((x - y).square().sum()) for x, y in zip(a, b))
    den = sum(float(y.square().sum()) for y in b)
    return (num / den) ** 0.5 if den > 0 else float("nan")


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("common", nargs="*", help="overrides for every config and the reference")
    parser.add_argument("--config", action="append", default=[], help="one config's overrides, quoted; repeatable")
    parser.add_argument("--checkpoint", type=Path, help="a Lightning checkpoint whose weights every config takes")
    parser.add_argument("--stage", type=int, default=2, help="training stage with nc=on")
    args = parser.parse_intermixed_args(argv)
    common, configs = args.common, args.config or [""]
    L.seed_everything(0, verbose=False)
    state = None
    if args.checkpoint is not None:
        if not args.checkpoint.is_file():
            raise SystemExit(f"gradient_error.py: {args.checkpoint}: no such checkpoint")
        state = torch.load(args.checkpoint, map_location="cpu", weights_only=False)["state_dict"]
    exact = gradients(common + ["compute=exact"], state, args.stage)
    rows = []
    for config in configs:
        grads = gradients(common + config.split(), state, args.stage)
        names = [n for n in exact if n in grads]
        groups = {group: [n for n in names if n.startswith(group + ".")] for group in ("geometry", "color")}
        row = {"config": config.split(), "common": common,
               **{f"{group}_error": round(relative([grads[n] for n in ns], [exact[n] for n in ns]), 4)
                  for group, ns in groups.items() if ns},
               "per_tensor": {n: round(relative([grads[n]], [exact[n]]), 4) for n in names}}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


if __name__ == "__main__":
    main()
