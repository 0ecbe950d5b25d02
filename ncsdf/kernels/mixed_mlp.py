"""The MLPs' forward passes with bf16 hidden layers (`hidden_precision: bf16`, ncsdf/compute.py).

The hidden layers' matmuls run under bf16 autocast (AMX or AVX512-BF16 on recent x86 CPUs, tensor cores on GPUs);
the input and output layers stay fp32 (the SDF comes out of an fp32 product), except the colour net's input layer
(`exact_input=False`) and, with the policy's `mixed_features`, the SDF networks' feature rows, which the colour net
reads in bf16. Everything outside the MLPs (encodings, grids, alpha, compositing) stays fp32. On top of autocast:

- the products on CPU take oneDNN's kernel with the bias (and a following ReLU) inside (ncsdf/kernels/linear.py:
  the same bits);
- a `FusedSoftplus` writes the dtype the next layer reads, so a change of precision happens inside its kernels;
- row counts on CPU are bucketed (`bucket_rows`);
- with the fused Softplus the skip connection joins in bf16 and its 1/sqrt(2) is folded into the next weight.

The plain fp32 forwards are the models' own (ncsdf/models/mlp.py); tests/test_mixed_precision.py compares both.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ncsdf.kernels.linear import hidden_linear
from ncsdf.kernels.softplus import FusedSoftplus

SKIP_SCALE = 1.0 / math.sqrt(2.0)  # the skip connection's join is scaled so that its variance stays that of h
ROW_BUCKET = 1024  # bf16 MLPs on CPU see row counts rounded up to a multiple of this (see `bucket_rows`)


def hidden_autocast(x: torch.Tensor, enabled: bool):
    """bf16 autocast on x's device for a hidden layer, or (disabled) exact fp32 even inside an outer autocast."""
    return torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=enabled)


def apply_layer(module: nn.Module, h: torch.Tensor, next_mixed: bool) -> torch.Tensor:
    """module(h); a FusedSoftplus also writes the dtype the next layer reads (bf16 for a mixed hidden layer,
    else at least fp32), so a change of precision happens inside its kernels instead of in a cast pass."""
    if isinstance(module, FusedSoftplus):
        return module(h, torch.bfloat16 if next_mixed else torch.promote_types(h.dtype, torch.float32))
    return module(h)


def bucket_rows(x: torch.Tensor) -> tuple[torch.Tensor, int]:
    """(x as a matrix with its rows zero-padded up to a multiple of ROW_BUCKET, x's row count); CPU only.

    Under bf16, oneDNN builds and keeps a kernel per matrix shape (up to 1024 of them, each with its own
    buffers), so an MLP fed a new row count every step (f_n on the samples with weight) grew the process by
    ~15 MiB a step (docs/performance.md). Padded rows are independent of the real ones (each row is its own MLP
    evaluation) and are cut off again by `unbucket_rows`, so they change no value or gradient.
    """
    rows = x.shape[:-1].numel()
    h = x.reshape(rows, x.shape[-1])
    padded = -(-rows // ROW_BUCKET) * ROW_BUCKET
    if x.device.type == "cpu" and padded != rows:
        h = nn.functional.pad(h, (0, 0, 0, padded - rows))
    return h, rows


def unbucket_rows(h: torch.Tensor, rows: int, like: torch.Tensor) -> torch.Tensor:
    """`bucket_rows`'s inverse: the first `rows` rows of h, in the leading shape of `like`."""
    if h.shape[0] != rows:  # (a slice of all rows would still copy the whole gradient in backward)
        h = h[:rows]
    return h.reshape(*like.shape[:-1], h.shape[-1])


def mlp_forward(modules: list[nn.Module], x: torch.Tensor, exact_input: bool) -> torch.Tensor:
    """A plain MLP's layers (Linear, activation, ..., Linear) on x with bf16 hidden layers; the input layer in fp32
    when `exact_input`, the output layer always."""
    last = len(modules) - 1
    first_mixed = 1 if exact_input else 0
    h, rows = bucket_rows(x)
    fused_relu = False
    for i, module in enumerate(modules):
        if fused_relu:  # this ReLU ran inside the previous layer's product
            fused_relu = False
            continue
        if i == last:
            h = h.float()
        mixed = first_mixed <= i < last
        with hidden_autocast(h, enabled=mixed):  # the output Linear stays fp32
            if mixed and isinstance(module, nn.Linear):
                fused_relu = type(modules[i + 1]) is nn.ReLU
                h = hidden_linear(h, module.weight, module.bias, relu=fused_relu)
            else:
                h = apply_layer(module, h, next_mixed=first_mixed <= i + 1 < last)
    return unbucket_rows(h, rows, x)


def sdf_hidden(layers: nn.ModuleList, activation: nn.Module, skip_layers: set[int], encoded: torch.Tensor) -> torch.Tensor:
    """The SDF MLP's last hidden activations (fp32) with bf16 hidden layers (the input layer stays fp32)."""
    h = encoded
    last = len(layers) - 1
    fused = isinstance(activation, FusedSoftplus)
    for i, layer in enumerate(layers):
        join_in_weight = False
        if i in skip_layers:
            if fused:  # h is bf16 already: join in bf16
                h = torch.cat([h, encoded.to(h.dtype)], dim=-1)
                # the layer's weight scaled by 1/sqrt(2) instead of the join: one 256 x 256 multiply instead of
                # an elementwise pass over the join, forward and in both backwards (the output layer reads it as is)
                join_in_weight = i != last
                if not join_in_weight:
                    h = h * SKIP_SCALE
            else:
                h = torch.cat([h.to(encoded.dtype), encoded], dim=-1) / math.sqrt(2.0)  # (a division: the exact path's rounding)
        if i == last:
            break
        with hidden_autocast(h, enabled=0 < i):  # the input layer stays fp32
            weight = layer.weight * SKIP_SCALE if join_in_weight else layer.weight
            if 0 < i:
                z = hidden_linear(h, weight, layer.bias)
            else:
                z = nn.functional.linear(h, weight, layer.bias)
            h = apply_layer(activation, z, next_mixed=i + 1 < last)
    return h.float()


def sdf_outputs(net: nn.Module, encoded: torch.Tensor, with_features: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
    """An `SDFMLP`'s (sdf, features) with bf16 hidden layers: row counts bucketed (mesh extraction's blocks vary),
    the output layer in fp32, its feature rows in bf16 under the policy's `mixed_features`."""
    padded, rows = bucket_rows(encoded)
    hidden = sdf_hidden(net.layers, net.activation, net.skip_layers, padded)
    feature_product = hidden_linear if net.compute.mixed_features else nn.functional.linear
    with hidden_autocast(hidden, enabled=False):  # the output layer stays fp32
        sdf, features = net.output_layer(hidden, with_features, feature_product)
    sdf = unbucket_rows(sdf, rows, encoded)
    features = None if features is None else unbucket_rows(features, rows, encoded)
    return sdf, features
