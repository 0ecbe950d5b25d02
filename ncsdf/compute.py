"""How the numbers are computed: one policy, resolved once from the config and applied to the modules.

The method (ncsdf/models/) is written as the plain computation: fp32 layers, nn.Softplus. A `ComputePolicy`
says what runs instead and `apply` hands it to every network that reads it, so no model constructor takes a
precision or kernel flag:

- `hidden_precision`: "bf16" runs the hidden layers of every MLP under bf16 autocast (ncsdf/kernels/mixed_mlp.py:
  the input and output layers stay fp32; the bf16 products on CPU take oneDNN's kernel with the bias inside,
  ncsdf/kernels/linear.py, the same bits as `F.linear`); "fp32" is exact.
- `fused_softplus`: every nn.Softplus becomes `FusedSoftplus` (ncsdf/kernels/softplus.py: its own first and
  second derivatives in compiled kernels).
- `mixed_features`: the SDF networks' feature rows as a bf16 product (the colour net's input reads them in bf16).
- `fused_adam`: torch's one-kernel Adam (the same update as the per-parameter loop up to float rounding).

The config exposes two settings, `compute=fast|exact` and `hidden_precision=auto|fp32|bf16` (`ComputePolicy.build`);
the up-sampling (`upsampling=cached|network`) is a config group of its own.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from collections.abc import Iterable

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from torch import nn

from ncsdf.kernels.softplus import THRESHOLD, FusedSoftplus
from ncsdf.utils.hardware import kernel_compiler, native_bf16, training_device_type

log = logging.getLogger(__name__)

MODES = ("fast", "exact")
HIDDEN_PRECISIONS = ("fp32", "bf16", "auto")


def resolve_precision(hidden_precision: str, device_type: str | None = None) -> str:
    """`hidden_precision` itself, or for "auto" bf16 on a GPU with native bf16 matmuls (compute capability 8.0+) and
    fp32 on CPUs and other GPUs. `device_type` None: the GPU if there is one, else the CPU. fp32 on CPUs even where
    bf16 is native: there it cost the default run F-score (docs/performance.md); `hidden_precision=bf16` still
    runs it."""
    if hidden_precision not in HIDDEN_PRECISIONS:
        raise ValueError(f"hidden_precision must be one of {HIDDEN_PRECISIONS}, got {hidden_precision!r}")
    if hidden_precision == "auto":
        device = training_device_type(device_type)
        return "bf16" if device == "cuda" and native_bf16(device) else "fp32"
    return hidden_precision


def device_for(accelerator: str) -> str | None:
    """The device type a Lightning `accelerator` trains on: "cpu", "cuda" (for "gpu" and "cuda"), or None for "auto"
    (the GPU if there is one)."""
    return {"cpu": "cpu", "gpu": "cuda", "cuda": "cuda"}.get(str(accelerator))


@dataclass(frozen=True)
class ComputePolicy:
    """What runs in place of the plain computation (module docstring); the defaults are the exact path."""

    hidden_precision: str = "fp32"
    fused_softplus: bool = False
    mixed_features: bool = False
    fused_adam: bool = False

    def __post_init__(self) -> None:
        if self.hidden_precision not in ("fp32", "bf16"):
            raise ValueError(f"ComputePolicy.hidden_precision must be 'fp32' or 'bf16' (resolved), "
                             f"got {self.hidden_precision!r}")

    @classmethod
    def build(cls, mode: str = "fast", hidden_precision: str = "auto", accelerator: str = "auto") -> ComputePolicy:
        """The policy of `compute=mode`: "fast" takes every faster path (the fused Softplus only with bf16 layers and
        where torch.compile can build kernels, where it was measured faster); "exact" none but the precision asked.
        `accelerator`: Lightning's (`trainer.accelerator`), which says whether the CPU or the GPU decides."""
        if mode not in MODES:
            raise ValueError(f"compute must be one of {MODES}, got {mode!r}")
        device_type = device_for(accelerator)
        precision = resolve_precision(hidden_precision, device_type)
        if mode == "exact":
            return cls(hidden_precision=precision)
        mixed = precision == "bf16"
        return cls(hidden_precision=precision, fused_softplus=mixed and kernel_compiler(device_type),
                   mixed_features=mixed, fused_adam=True)

    @property
    def mixed(self) -> bool:
        """Whether the hidden layers run in bf16."""
        return self.hidden_precision == "bf16"

    def apply(self, module: nn.Module) -> nn.Module:
        """Hand this policy to every network in `module` that reads one (a class attribute `compute`) and, with
        `fused_softplus`, replace each nn.Softplus by the fused one (no parameters: the state dict is unchanged)."""
        for sub in module.modules():
            if isinstance(getattr(type(sub), "compute", None), ComputePolicy):
                sub.compute = self
        if self.fused_softplus:
            for parent in list(module.modules()):
                for name, child in list(parent.named_children()):
                    if type(child) is nn.Softplus and child.threshold == THRESHOLD:
                        setattr(parent, name, FusedSoftplus(beta=child.beta))
        return module

    def adam(self, groups: Iterable[dict], lr: float) -> torch.optim.Adam:
        """Adam over parameter groups, fused (one kernel for all parameters) under `fused_adam`."""
        return torch.optim.Adam(groups, lr=lr, fused=self.fused_adam or None)

    def describe(self) -> str:
        return (f"hidden layers {self.hidden_precision}, softplus {'fused' if self.fused_softplus else 'native'}, "
                f"feature rows {'bf16' if self.mixed_features else 'fp32'}, adam {'fused' if self.fused_adam else 'loop'}")


EXACT = ComputePolicy()


def resolve_config(cfg: DictConfig) -> None:
    """Replace `hidden_precision: auto` by what this machine runs (on the device `trainer.accelerator` names), so
    that the run's saved config records the choice."""
    if "hidden_precision" not in cfg:
        return
    accelerator = OmegaConf.select(cfg, "trainer.accelerator", default="auto")
    with open_dict(cfg):
        cfg.hidden_precision = resolve_precision(cfg.hidden_precision, device_for(accelerator))
