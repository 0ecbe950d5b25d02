"""The MLPs: a plain MLP (colour, normal compensation, hybrid decoder) and the geometric-init SDF MLP
(NeuS / IGR initialisation, for SDF outputs), both with a choice of hidden-layer precision.

`hidden_precision="bf16"` runs the hidden layers' matmuls under bf16 autocast (AMX or AVX512-BF16 on
recent x86 CPUs, tensor cores on GPUs); `"auto"` (the config's default) chooses bf16 on a GPU with native
bf16 matmuls (`ncsdf.utils.hardware.native_bf16`) and fp32 on CPUs (see `check_precision`). The input and
output layers stay fp32 (the SDF comes out of an fp32 product), except the colour net's input layer
(`exact_input=False`) and, with `feature_precision="hidden"`, the SDF networks' feature rows, which the colour
net reads in bf16. Everything outside the MLPs (encodings, grids, alpha, compositing) stays fp32.
"fp32" is the exact path.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import nn

from ncsdf.models.linear import check_linear_kernel, hidden_linear
from ncsdf.models.softplus import FusedSoftplus, softplus_factory
from ncsdf.utils.hardware import native_bf16, training_device_type

HIDDEN_PRECISIONS = ("fp32", "bf16", "auto")
SDF_HEADS = ("separate", "joint")
FEATURE_PRECISIONS = ("fp32", "hidden")
SKIP_SCALE = 1.0 / math.sqrt(2.0)  # the skip connection's join is scaled so that its variance stays that of h


def split_sdf(out: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A network's output (..., 1 + F) -> (sdf (..., 1), features (..., F)). `split`, not two slices: its
    backward writes one gradient tensor, where each slice's writes a full-size zero-padded one and adds them
    (the same values: adding zeros is exact)."""
    return out.split([1, out.shape[-1] - 1], dim=-1)


def check_precision(hidden_precision: str, device_type: str | None = None) -> str:
    """The precision to run: `hidden_precision` itself, or for "auto" bf16 on a GPU with native bf16 matmuls
    (compute capability 8.0+) and fp32 (the exact path) on CPUs and other GPUs. `device_type` None: the GPU if
    there is one, else the CPU. fp32 on CPUs even where bf16 is native: there it cost the default run F-score
    (docs/method.md, `hidden_precision`); `hidden_precision=bf16` still runs it."""
    if hidden_precision not in HIDDEN_PRECISIONS:
        raise ValueError(f"hidden_precision must be one of {HIDDEN_PRECISIONS}, got {hidden_precision!r}")
    if hidden_precision == "auto":
        device = training_device_type(device_type)
        return "bf16" if device == "cuda" and native_bf16(device) else "fp32"
    return hidden_precision


def apply_layer(module: nn.Module, h: torch.Tensor, next_mixed: bool) -> torch.Tensor:
    """module(h); a FusedSoftplus also writes the dtype the next layer reads (bf16 for a mixed hidden layer,
    else at least fp32), so a change of precision happens inside its kernels instead of in a cast pass."""
    if isinstance(module, FusedSoftplus):
        return module(h, torch.bfloat16 if next_mixed else torch.promote_types(h.dtype, torch.float32))
    return module(h)


def hidden_autocast(x: torch.Tensor, enabled: bool):
    """bf16 autocast on x's device for a hidden layer, or (disabled) exact fp32 even inside an outer autocast."""
    return torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=enabled)


ROW_BUCKET = 1024  # bf16 MLPs on CPU see row counts rounded up to a multiple of this (see `bucket_rows`)


def bucket_rows(x: torch.Tensor) -> tuple[torch.Tensor, int]:
    """(x as a matrix with its rows zero-padded up to a multiple of ROW_BUCKET, x's row count); CPU only.

    Under bf16, oneDNN builds and keeps a kernel per matrix shape (up to 1024 of them, each with its own
    buffers), so an MLP fed a new row count every step (f_n on the samples with weight) grew the process by
    ~15 MiB a step (docs/results.md). Padded rows are independent of the real ones (each row is its own MLP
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


class MLP(nn.Sequential):
    """A plain MLP: `num_layers` hidden layers of `hidden_dim`, each followed by `activation()`. `linear_kernel`:
    how the bf16 layers' products run on CPU (ncsdf/models/linear.py)."""

    def __init__(self, in_dim: int, hidden_dim: int, num_layers: int, out_dim: int,
                 activation: Callable[[], nn.Module] = nn.ReLU, hidden_precision: str = "fp32",
                 exact_input: bool = True, linear_kernel: str = "native") -> None:
        layers: list[nn.Module] = []
        dim = in_dim
        for _ in range(num_layers):
            layers += [nn.Linear(dim, hidden_dim), activation()]
            dim = hidden_dim
        layers.append(nn.Linear(dim, out_dim))
        super().__init__(*layers)
        self.hidden_precision = check_precision(hidden_precision)
        self.exact_input = exact_input
        self.linear_kernel = check_linear_kernel(linear_kernel)

    @property
    def input_dtype(self) -> torch.dtype:
        """The dtype the input layer computes in: bf16 for a mixed input layer (`exact_input=False` under bf16),
        else fp32. A caller that joins several inputs can cast each part to it and join once, in that dtype."""
        return torch.bfloat16 if self.hidden_precision == "bf16" and not self.exact_input else torch.float32

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.hidden_precision == "fp32":
            return super().forward(x)
        modules = list(self)
        last = len(modules) - 1
        first_mixed = 1 if self.exact_input else 0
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
                    h = hidden_linear(h, module.weight, module.bias, self.linear_kernel, relu=fused_relu)
                else:
                    h = apply_layer(module, h, next_mixed=first_mixed <= i + 1 < last)
        return unbucket_rows(h, rows, x)


class SDFMLP(nn.Module):
    """Softplus MLP with a mid skip connection and NeuS/IGR geometric initialisation; returns (sdf, features).

    `inside_out=True` gives SDF ~ radius - |x| at initialisation: positive around the cameras at the
    centre of the room and negative outside (SDF positive in free space, docs/conventions.md).

    `feature_precision` ("fp32" | "hidden"): with the separate head, the feature rows' product in fp32 or at the
    hidden layers' precision (bf16 under bf16: the colour net's input layer reads them in bf16 anyway); the SDF row
    is always an fp32 product.

    `sdf_head`: how the output layer (one Linear of 1 + F rows) is applied. "joint" multiplies all its rows at once
    and splits the result. "separate" multiplies the SDF row and the feature rows as two products of the same
    weights: the SDF gradient that the eikonal and normal losses differentiate then runs through the one SDF row
    (an outer product) instead of a product with the zero-padded (N, 1 + F) gradient, and `sdf()` (up-sampling,
    mesh export) skips the feature rows. The same values up to the products' rounding (tests/test_models.py).

    `linear_kernel`: how the bf16 layers' products run on CPU (ncsdf/models/linear.py).
    """

    def __init__(
        self,
        in_dim: int,
        out_dim: int,
        hidden_dim: int,
        num_layers: int,
        skip_layers: tuple[int, ...],
        num_identity_inputs: int,
        radius: float,
        inside_out: bool,
        weight_norm: bool,
        softplus_beta: float,
        hidden_precision: str = "fp32",
        softplus_impl: str = "native",
        sdf_head: str = "separate",
        feature_precision: str = "hidden",
        linear_kernel: str = "native",
    ) -> None:
        super().__init__()
        if sdf_head not in SDF_HEADS:
            raise ValueError(f"sdf_head must be one of {SDF_HEADS}, got {sdf_head!r}")
        if feature_precision not in FEATURE_PRECISIONS:
            raise ValueError(f"feature_precision must be one of {FEATURE_PRECISIONS}, got {feature_precision!r}")
        self.sdf_head = sdf_head
        self.linear_kernel = check_linear_kernel(linear_kernel)
        self.hidden_precision = check_precision(hidden_precision)
        # the joint head is one fp32 product of the SDF row and the feature rows, whatever feature_precision says
        self.mixed_features = feature_precision == "hidden" and self.hidden_precision == "bf16" and sdf_head == "separate"
        dims = [in_dim] + [hidden_dim] * num_layers + [out_dim]
        self.skip_layers = set(skip_layers)
        if self.skip_layers and hidden_dim <= in_dim:
            raise ValueError(
                f"hidden_dim={hidden_dim} must exceed the encoded input width {in_dim} to use skip_layers="
                f"{sorted(self.skip_layers)}; widen the MLP, use fewer frequencies, or set skip_layers=[]"
            )
        self.layers = nn.ModuleList()
        for i in range(len(dims) - 1):
            out = dims[i + 1] - in_dim if (i + 1) in self.skip_layers else dims[i + 1]
            layer = nn.Linear(dims[i], out)
            self._geometric_init(layer, i, len(dims) - 2, in_dim, num_identity_inputs, radius, inside_out, out_dim)
            if weight_norm:
                layer = nn.utils.parametrizations.weight_norm(layer)
            self.layers.append(layer)
        self.activation = softplus_factory(softplus_beta, softplus_impl, self.hidden_precision)()

    def _geometric_init(self, layer, i, last, in_dim, n_id, radius, inside_out, out_dim) -> None:
        with torch.no_grad():
            if i == last:
                sign = -1.0 if inside_out else 1.0
                nn.init.normal_(layer.weight, mean=sign * math.sqrt(math.pi) / math.sqrt(layer.in_features), std=1e-4)
                nn.init.constant_(layer.bias, radius if inside_out else -radius)
                return
            nn.init.constant_(layer.bias, 0.0)
            nn.init.normal_(layer.weight, 0.0, math.sqrt(2) / math.sqrt(layer.out_features))
            if i == 0:
                layer.weight[:, n_id:] = 0.0  # encoded frequencies start silent
            if i in self.skip_layers and in_dim > n_id:
                layer.weight[:, -(in_dim - n_id):] = 0.0  # skip-concatenated frequencies start silent

    def forward(self, encoded: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(sdf (..., 1), features (..., F)) at the encoded points."""
        return self._outputs(encoded, with_features=True)

    def sdf(self, encoded: torch.Tensor) -> torch.Tensor:
        """The SDF (..., 1) alone; with `sdf_head="separate"` without computing the feature rows."""
        return self._outputs(encoded, with_features=False)[0]

    def _outputs(self, encoded: torch.Tensor, with_features: bool) -> tuple[torch.Tensor, torch.Tensor | None]:
        """(sdf, features); features None when not asked for and the head can skip them."""
        bucketed = self.hidden_precision == "bf16"  # row counts bucketed (mesh extraction's blocks vary)
        padded, rows = bucket_rows(encoded) if bucketed else (encoded, 0)
        hidden = self._hidden(padded)
        out = self.layers[-1]
        with hidden_autocast(hidden, enabled=False):  # the output layer stays fp32
            if self.sdf_head == "joint":
                sdf, features = split_sdf(out(hidden))
            else:
                weight, bias = out.weight, out.bias  # (a weight-normed layer computes its weight once)
                sdf = nn.functional.linear(hidden, weight[:1], bias[:1])
                features = None
                if with_features and self.mixed_features:
                    features = hidden_linear(hidden, weight[1:], bias[1:], self.linear_kernel)
                elif with_features:
                    features = nn.functional.linear(hidden, weight[1:], bias[1:])
        if bucketed:
            sdf = unbucket_rows(sdf, rows, encoded)
            features = None if features is None else unbucket_rows(features, rows, encoded)
        return sdf, features

    def _hidden(self, encoded: torch.Tensor) -> torch.Tensor:
        """The last hidden layer's activations (fp32), which the output layer reads."""
        h = encoded
        last = len(self.layers) - 1
        mixed = self.hidden_precision == "bf16"
        fused = isinstance(self.activation, FusedSoftplus)
        for i, layer in enumerate(self.layers):
            join_in_weight = False
            if i in self.skip_layers:
                if mixed and fused:  # h is bf16 already: join in bf16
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
            with hidden_autocast(h, enabled=mixed and 0 < i):  # the input layer stays fp32
                weight = layer.weight * SKIP_SCALE if join_in_weight else layer.weight
                if mixed and 0 < i:
                    z = hidden_linear(h, weight, layer.bias, self.linear_kernel)
                else:
                    z = nn.functional.linear(h, weight, layer.bias)
                h = apply_layer(self.activation, z, next_mixed=mixed and i + 1 < last)
        return h.float() if mixed else h
