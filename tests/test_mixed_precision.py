"""ComputePolicy(hidden_precision="bf16") (the fast path, ncsdf/kernels/mixed_mlp.py) against the exact fp32 path: same weights, same inputs; values,
SDF gradients and parameter gradients agree within bf16's tolerance, and the switch is rejected when
misspelt."""

from __future__ import annotations

import copy

import pytest
import torch
from torch.utils._python_dispatch import TorchDispatchMode

from ncsdf.compute import ComputePolicy
from ncsdf.models.color import ColorNet
from ncsdf.models.compensation import NormalCompensation
from ncsdf.models.geometry import MLPGeometry
from ncsdf.models.mlp import MLP
from tests.conftest import TINY_GEOMETRIES, tiny_geometry

# bf16 keeps 8 bits of mantissa: relative errors of ~1e-2 after a few layers. Stated tolerances:
REL_VALUE = 0.03      # SDF, features, colours: |fast - exact| / (|exact| scale)
MEAN_ANGLE_DEG = 1.0  # SDF normals (normalised gradients), mean over points
REL_PARAM_GRAD = 0.1  # parameter gradients, as a whole (norm of the difference / norm)


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).norm() / b.norm().clamp_min(1e-12))


def fast_copy(module: torch.nn.Module) -> torch.nn.Module:
    return ComputePolicy(hidden_precision="bf16").apply(copy.deepcopy(module))


@pytest.mark.parametrize("name", TINY_GEOMETRIES)
def test_geometry_bf16_matches_fp32(name):
    torch.manual_seed(0)
    exact = tiny_geometry(name)
    with torch.no_grad():  # move away from the initial sphere so that the hidden layers matter
        for p in exact.parameters():
            p.add_(0.05 * torch.randn_like(p))
    fast = fast_copy(exact)
    x = torch.rand(2048, 3) * 1.6 - 0.8
    outputs = []
    for model in (exact, fast):
        sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
        loss = sdf.abs().mean() + ((grad.norm(dim=-1) - 1) ** 2).mean() + feature.square().mean()
        params = torch.autograd.grad(loss, list(model.parameters()), allow_unused=True)
        outputs.append((sdf, feature, grad, params))
    (s0, f0, g0, p0), (s1, f1, g1, p1) = outputs
    assert s1.dtype == torch.float32 and g1.dtype == torch.float32  # outputs stay fp32
    assert relative(s1, s0) < REL_VALUE and relative(f1, f0) < REL_VALUE and relative(g1, g0) < REL_VALUE
    cos = torch.nn.functional.cosine_similarity(g1, g0, dim=-1).clamp(-1, 1)
    assert torch.rad2deg(torch.acos(cos)).mean() < MEAN_ANGLE_DEG
    flat0 = torch.cat([p.reshape(-1) for p in p0 if p is not None])
    flat1 = torch.cat([p.reshape(-1) for p in p1 if p is not None])
    assert relative(flat1, flat0) < REL_PARAM_GRAD
    assert not torch.equal(s1, s0)  # the fast path really ran in another precision


def test_colour_and_compensation_bf16_match_fp32():
    torch.manual_seed(1)
    n = 4096
    x, v = torch.rand(n, 3), torch.nn.functional.normalize(torch.randn(n, 3), dim=-1)
    normal, feature = torch.nn.functional.normalize(torch.randn(n, 3), dim=-1), torch.randn(n, 16)
    color = ColorNet(feature_dim=16, hidden_dim=64)
    comp = NormalCompensation(feature_dim=16, hidden_dim=64)
    with torch.no_grad():
        comp.mlp[-1].weight.normal_(0, 0.1)  # leave the zero start so the angles are not all zero
    for exact in (color, comp):
        fast = fast_copy(exact)
        a, b = exact(x, v, normal, feature), fast(x, v, normal, feature)
        assert b.dtype == torch.float32 and relative(b, a) < REL_VALUE and not torch.equal(a, b)


def test_hidden_precision_is_checked():
    from ncsdf.compute import resolve_precision

    with pytest.raises(ValueError, match="hidden_precision must be one of"):
        resolve_precision("fp16")
    with pytest.raises(ValueError, match="must be 'fp32' or 'bf16'"):
        ComputePolicy(hidden_precision="half")
    with pytest.raises(ValueError, match="compute must be one of"):
        ComputePolicy.build("fastest")


def test_fp32_path_is_exactly_the_plain_sequential():
    torch.manual_seed(2)
    mlp = MLP(5, 16, 3, 2)
    x = torch.randn(100, 5)
    assert torch.equal(mlp(x), torch.nn.Sequential(*list(mlp))(x))


class ProductSizes(TorchDispatchMode):
    """The sizes of every operand of every matrix product dispatched while active, forward and backward (the
    hidden layers' products are functional calls, `F.linear` or oneDNN's linear, not Linear modules' forwards)."""

    PRODUCTS = ("mm", "addmm", "bmm", "_linear_pointwise")

    def __init__(self) -> None:
        super().__init__()
        self.sizes: set[int] = set()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func.overloadpacket.__name__ in self.PRODUCTS:
            self.sizes.update(size for a in args if isinstance(a, torch.Tensor) for size in a.shape)
        return func(*args, **(kwargs or {}))


@pytest.mark.parametrize("name", ["compensation_mlp", "sdf_mlp"])
def test_bf16_row_counts_are_bucketed_without_changing_values_or_gradients(name, monkeypatch):
    """Under bf16 the MLPs pad their rows to a multiple of ROW_BUCKET (oneDNN keeps a kernel per shape, so a
    new row count each step grew memory): the products see only the bucketed count, forward and backward, and the
    values, SDF gradients and parameter gradients equal those of the unpadded evaluation (ROW_BUCKET = 1)."""
    from ncsdf.kernels import mixed_mlp as mlp_module

    torch.manual_seed(0)
    if name == "compensation_mlp":
        model = MLP(30, 64, 4, 3)
    else:
        model = MLPGeometry(num_layers=4, hidden_dim=64, feature_dim=16, skip_layers=(2,))
    ComputePolicy(hidden_precision="bf16").apply(model)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))

    def evaluate(x):
        if name == "compensation_mlp":
            out = model(x)
            params = torch.autograd.grad(out.square().sum(), list(model.parameters()))
            return [out.detach()] + list(params)
        sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
        loss = sdf.abs().sum() + ((grad.norm(dim=-1) - 1) ** 2).sum() + feature.square().sum()
        return [sdf.detach(), grad.detach()] + list(torch.autograd.grad(loss, list(model.parameters())))

    for rows in (1000, 1500, 2049):
        x = torch.rand(rows, 30 if name == "compensation_mlp" else 3) * 1.6 - 0.8
        with ProductSizes() as products:
            bucketed = evaluate(x)
        padded = -(-rows // mlp_module.ROW_BUCKET) * mlp_module.ROW_BUCKET
        assert padded in products.sizes and rows not in products.sizes, (rows, sorted(products.sizes))
        monkeypatch.setattr(mlp_module, "ROW_BUCKET", 1)
        plain = evaluate(x)
        monkeypatch.undo()
        assert bucketed[0].shape == plain[0].shape and bucketed[0].shape[0] == rows
        for a, b in zip(bucketed, plain):
            torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-5)


def _outputs_and_parameter_gradients(model: torch.nn.Module, x: torch.Tensor):
    sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
    loss = sdf.abs().mean() + ((grad.norm(dim=-1) - 1) ** 2).mean() + feature.float().square().mean()
    params = torch.autograd.grad(loss, list(model.parameters()), allow_unused=True)
    return sdf, feature, grad, torch.cat([p.reshape(-1) for p in params if p is not None])


@pytest.mark.parametrize("name", ["mlp", "grid"])
def test_bf16_feature_rows_and_the_fused_skip_join_match_fp32(name):
    """The policy's `mixed_features` under bf16 (the feature rows as a bf16 product; with the fused Softplus the skip
    join's 1/sqrt(2) in the layer's weight instead of a pass over the join) against the exact fp32 path, within bf16's
    tolerance; the features come out in bf16, the SDF and its gradient in fp32 and bit for bit as with fp32 feature rows
    (the SDF row does not read the feature rows)."""
    torch.manual_seed(0)
    exact = tiny_geometry(name)
    with torch.no_grad():
        for p in exact.parameters():
            p.add_(0.05 * torch.randn_like(p))
    fast = {precision: tiny_geometry(name, ComputePolicy(hidden_precision="bf16", fused_softplus=True,
                                                         mixed_features=precision == "hidden"))
            for precision in ("fp32", "hidden")}
    for model in fast.values():
        model.load_state_dict(exact.state_dict())
    x = torch.rand(2048, 3) * 1.6 - 0.8
    s0, f0, g0, p0 = _outputs_and_parameter_gradients(exact, x)
    s1, f1, g1, p1 = _outputs_and_parameter_gradients(fast["hidden"], x)
    s2, f2, g2, _ = _outputs_and_parameter_gradients(fast["fp32"], x)
    assert f1.dtype == torch.bfloat16 and f2.dtype == torch.float32 and s1.dtype == g1.dtype == torch.float32
    assert relative(s1, s0) < REL_VALUE and relative(f1.float(), f0) < REL_VALUE and relative(g1, g0) < REL_VALUE
    assert relative(p1, p0) < REL_PARAM_GRAD
    assert torch.equal(s1, s2) and torch.equal(g1, g2)
    assert not torch.equal(f1.float(), f2)  # the feature rows really ran in bf16


def test_mixed_features_apply_to_the_separate_rows_under_bf16():
    x = torch.rand(8, 3)
    for precision, joint, dtype in (("fp32", False, torch.float32),  # under fp32 hidden layers the rows are fp32
                                    ("bf16", True, torch.float32),   # the joint output is one fp32 product
                                    ("bf16", False, torch.bfloat16)):
        model = MLPGeometry(num_layers=2, hidden_dim=32, feature_dim=4, skip_layers=(), joint_output=joint)
        ComputePolicy(hidden_precision=precision, mixed_features=True).apply(model)
        assert model(x)[1].dtype == dtype, (precision, joint)


def test_the_config_hands_one_policy_to_every_network():
    """`compute=fast hidden_precision=bf16` reaches every MLP of the system (the hybrid's branch and decoder, the
    colour net, f_n) and, where torch.compile builds kernels, replaces every Softplus; `compute=exact` none."""
    from hydra.utils import instantiate
    from torch import nn

    from ncsdf.kernels.softplus import FusedSoftplus
    from ncsdf.models.mlp import SDFMLP
    from ncsdf.utils.hardware import kernel_compiler
    from tests.conftest import compose_config

    for overrides, mixed in ((["hidden_precision=bf16"], True), (["compute=exact", "hidden_precision=bf16"], True),
                             (["compute=exact"], False)):
        system = instantiate(compose_config(["nc=on", *overrides]).system)
        networks = [m for m in system.modules() if isinstance(m, (MLP, SDFMLP))]
        assert len(networks) >= 4, overrides
        assert all(m.compute is system.compute for m in networks)
        assert system.compute.mixed is mixed
        fused = system.compute.fused_softplus
        assert fused is (overrides == ["hidden_precision=bf16"] and kernel_compiler())
        softplus = [m for m in system.modules() if isinstance(m, (nn.Softplus, FusedSoftplus))]
        assert softplus and all(isinstance(m, FusedSoftplus if fused else nn.Softplus) for m in softplus)


def test_colour_net_joins_its_inputs_in_its_input_layers_dtype():
    """ColorNet casts each input to the dtype its input layer computes in and joins them once: under bf16 the same
    colours and input gradients, bit for bit, as the fp32 join that autocast rounds; bf16 features into fp32 colour
    layers give the colours of their fp32 values."""
    torch.manual_seed(2)
    n = 1500
    x, v = torch.rand(n, 3), torch.nn.functional.normalize(torch.randn(n, 3), dim=-1)
    normal, feature = torch.nn.functional.normalize(torch.randn(n, 3), dim=-1), torch.randn(n, 16)
    color = ComputePolicy(hidden_precision="bf16").apply(ColorNet(feature_dim=16, hidden_dim=64))
    assert color.mlp.input_dtype == torch.bfloat16
    grads = []
    for joined_by in ("net", "fp32 join"):
        normal_in, feature_in = normal.clone().requires_grad_(), feature.clone().requires_grad_()
        if joined_by == "net":
            rgb = color(x, v, normal_in, feature_in)
        else:
            rgb = torch.sigmoid(color.mlp(torch.cat([x, color.view_encoding(v), normal_in, feature_in], dim=-1)))
        grads.append((rgb, *torch.autograd.grad(rgb.square().sum(), [normal_in, feature_in])))
    for a, b in zip(*grads):
        assert torch.equal(a, b)
    exact = ColorNet(feature_dim=16, hidden_dim=64)
    assert exact.mlp.input_dtype == torch.float32
    half = feature.bfloat16()
    assert torch.equal(exact(x, v, normal, half), exact(x, v, normal, half.float()))
