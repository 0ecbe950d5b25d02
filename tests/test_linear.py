"""The bf16 hidden layers' products with the bias inside oneDNN's kernel (the only path) against the plain path
it replaces, F.linear under bf16 autocast: the same bits forward, in the SDF gradient and in the parameter gradients of
a loss on it; the first backward computes no parameter products; the switch reaches every MLP from the config."""

from __future__ import annotations

import pytest
import torch
from hydra.utils import instantiate
from torch import nn
from torch.utils._python_dispatch import TorchDispatchMode

from ncsdf.compute import ComputePolicy
from ncsdf.kernels import linear
from ncsdf.kernels.linear import hidden_linear, takes_onednn_path
from ncsdf.models.color import ColorNet
from tests.conftest import TINY_GEOMETRIES, perturbed_pair, tiny_geometry

needs_onednn_bf16 = pytest.mark.skipif(not linear.ONEDNN_BF16, reason="torch runs bf16 products with oneDNN only on "
                                       "CPUs with AVX-512 (or AMX); elsewhere hidden_linear is the native path")


def native_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None, relu: bool = False) -> torch.Tensor:
    """The plain path that oneDNN's replaces: F.linear under bf16 autocast (then ReLU)."""
    with torch.autocast(x.device.type, dtype=torch.bfloat16):
        z = nn.functional.linear(x, weight, bias)
    return torch.relu(z) if relu else z


LINEAR = {"native": native_linear, "onednn": hidden_linear}


def two_layer_eikonal(kernel: str, leaf_bf16_weight: bool = False) -> list[torch.Tensor]:
    """SDF, its gradient, the loss and every parameter gradient of a small Softplus net whose hidden layer is
    `hidden_linear` (the eikonal loss's double backward runs through it)."""
    torch.manual_seed(0)
    first, hidden, out = nn.Linear(3, 64), nn.Linear(64, 64), nn.Linear(64, 1)
    weight = hidden.weight.detach().bfloat16().requires_grad_() if leaf_bf16_weight else hidden.weight
    x = torch.randn(4096, 3, requires_grad=True)
    h = nn.functional.softplus(first(x), beta=10).bfloat16()
    z = LINEAR[kernel](h, weight, hidden.bias)
    sdf = out(nn.functional.softplus(z, beta=10).float())
    (grad,) = torch.autograd.grad(sdf, x, torch.ones_like(sdf), create_graph=True)
    loss = ((grad.norm(dim=-1) - 1) ** 2).mean() + sdf.square().mean()
    params = [*first.parameters(), weight, hidden.bias, *out.parameters()]
    return [z, sdf, grad, loss, *torch.autograd.grad(loss, params)]


@needs_onednn_bf16
@pytest.mark.parametrize("leaf_bf16_weight", [False, True])
def test_onednn_product_computes_the_bits_of_autocast_linear_through_the_double_backward(leaf_bf16_weight):
    native, onednn = (two_layer_eikonal(k, leaf_bf16_weight) for k in ("native", "onednn"))
    assert native[0].dtype == onednn[0].dtype == torch.bfloat16
    for i, (a, b) in enumerate(zip(native, onednn)):
        assert torch.equal(a, b), (i, float((a.float() - b.float()).abs().max()))


class CountOps(TorchDispatchMode):
    def __init__(self) -> None:
        super().__init__()
        self.counts: dict[str, int] = {}

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        name = func.overloadpacket.__name__
        self.counts[name] = self.counts.get(name, 0) + 1
        return func(*args, **(kwargs or {}))


@needs_onednn_bf16
def test_first_backward_computes_only_the_input_gradient_and_the_full_backward_all_three():
    """The SDF gradient's first backward asks for x's gradient alone: one product, as addmm's node does; a backward
    into the parameters computes the weight's product and the bias's sum too (it fails if they were skipped always
    or computed always)."""
    weight, bias = torch.randn(64, 64, requires_grad=True), torch.randn(64, requires_grad=True)
    for kernel in ("native", "onednn"):
        x = torch.randn(2048, 64, dtype=torch.bfloat16, requires_grad=True)
        z = LINEAR[kernel](x, weight, bias)
        with CountOps() as first:
            torch.autograd.grad(z, x, torch.ones_like(z), create_graph=True)
        assert first.counts.get("mm", 0) == 1 and first.counts.get("sum", 0) == 0, (kernel, first.counts)
        with CountOps() as full:
            z.backward(torch.ones_like(z))
        assert full.counts.get("mm", 0) == 2 and full.counts.get("sum", 0) == 1, (kernel, full.counts)
        assert weight.grad is not None and bias.grad is not None
        weight.grad = bias.grad = None


@needs_onednn_bf16
def test_relu_inside_the_product_computes_the_bits_of_linear_then_relu():
    """`relu=True` (the colour net's layers): ReLU in oneDNN's kernel, the same bits as F.linear under autocast and
    then ReLU, in the values, an input gradient taken with create_graph and the parameter gradients of a loss on
    it; no separate ReLU pass runs forward."""
    torch.manual_seed(0)
    weight, bias = torch.randn(64, 64, requires_grad=True), torch.randn(64, requires_grad=True)
    x0 = torch.randn(2048, 64).bfloat16()
    results, forward_ops = [], []
    for kernel in ("native", "onednn"):
        x = x0.clone().requires_grad_(True)
        with CountOps() as forward:
            h = LINEAR[kernel](x, weight, bias, relu=True)
        (grad_x,) = torch.autograd.grad(h.float().square().sum(), x, create_graph=True)
        loss = grad_x.float().square().sum()
        results.append([h, grad_x, loss, *torch.autograd.grad(loss, [weight, bias])])
        forward_ops.append(forward.counts)
    assert (results[0][0] == 0).any() and (results[0][0] > 0).any()  # the ReLU cut some values and kept others
    for i, (a, b) in enumerate(zip(*results)):
        assert torch.equal(a, b), (i, float((a.float() - b.float()).abs().max()))
    relu_ops = {"relu", "clamp_min", "threshold"}
    assert relu_ops & set(forward_ops[0]) and not relu_ops & set(forward_ops[1]), forward_ops


@pytest.mark.filterwarnings("ignore:TF32 acceleration")
def test_other_products_take_the_native_path():
    x = torch.randn(2048, 64, dtype=torch.bfloat16)
    weight, bias = torch.randn(64, 64), torch.randn(64)
    assert takes_onednn_path(x, weight, bias) is linear.ONEDNN_BF16
    assert not takes_onednn_path(x, weight, None)                   # no bias: addmm is not called
    assert not takes_onednn_path(x[None], weight, bias)             # 3-D input
    assert not takes_onednn_path(x[:4, :8], weight[:8, :8], bias[:8])  # a product torch keeps off oneDNN
    with torch.backends.mkldnn.flags(enabled=False):
        assert not takes_onednn_path(x, weight, bias)
    for args in ((x, weight, None), (x[None], weight, bias)):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            expected = nn.functional.linear(*args)
        assert torch.equal(hidden_linear(*args), expected)


@needs_onednn_bf16
@pytest.mark.parametrize("softplus", ["native", "fused"])
@pytest.mark.parametrize("name", TINY_GEOMETRIES)
def test_bf16_geometries_and_colour_net_compute_the_same_bits(name, softplus, monkeypatch):
    """Each geometry's SDF, features and SDF gradient, the colour net's rgb on them, and every parameter gradient of
    a loss on all of them, with oneDNN's product and with the plain F.linear under autocast (oneDNN's path turned
    off); the fused Softplus covers the skip layer whose join is scaled in the weight."""
    policy = ComputePolicy(hidden_precision="bf16", fused_softplus=softplus == "fused", mixed_features=True)
    geometries = perturbed_pair(lambda kernel: tiny_geometry(name, policy), "native", "onednn")
    models = {}
    for kernel, geometry in zip(("native", "onednn"), geometries):
        torch.manual_seed(0)
        models[kernel] = (geometry, policy.apply(ColorNet(feature_dim=16, hidden_dim=32, num_layers=2)))
    x = torch.rand(2048, 3) * 1.6 - 0.8
    dirs = nn.functional.normalize(torch.randn(2048, 3), dim=-1)
    results = {}
    for kernel, (geometry, color) in models.items():
        monkeypatch.setattr(linear, "takes_onednn_path", takes_onednn_path if kernel == "onednn" else
                            lambda *args: False)
        sdf, feature, grad = geometry.sdf_and_gradient(x, create_graph=True)
        rgb = color(x, dirs, nn.functional.normalize(grad, dim=-1), feature)
        loss = sdf.abs().mean() + ((grad.norm(dim=-1) - 1) ** 2).mean() + rgb.square().mean()
        params = [*geometry.parameters(), *color.parameters()]
        grads = torch.autograd.grad(loss, params, allow_unused=True)
        results[kernel] = [geometry.sdf(x), sdf, feature, grad, rgb, loss, *(g for g in grads if g is not None)]
    for i, (a, b) in enumerate(zip(results["native"], results["onednn"])):
        assert torch.equal(a, b), (name, softplus, i, float((a.float() - b.float()).abs().max()))
