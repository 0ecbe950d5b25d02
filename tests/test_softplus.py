"""softplus=fused (FusedSoftplus: own first and second derivatives, compiled kernels) against nn.Softplus, the
exact path it replaces: values, SDF gradients and the parameter gradients of an eikonal loss (a second-order
quantity) agree, eager and compiled, fp32 and bf16, on every geometry."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from ncsdf.compute import ComputePolicy
from ncsdf.kernels.softplus import FusedSoftplus
from tests.conftest import TINY_GEOMETRIES, perturbed_pair, tiny_geometry

BETA = 100.0


def test_eager_kernels_pass_gradcheck_and_gradgradcheck():
    z = (torch.randn(64, dtype=torch.float64) * 0.05).requires_grad_(True)  # beta z spans the curved part
    act = FusedSoftplus(BETA, compile=False)
    assert torch.autograd.gradcheck(act, (z,))
    assert torch.autograd.gradgradcheck(act, (z,))


@pytest.mark.parametrize("compile", [False, True])
def test_values_and_two_derivatives_match_native(compile):
    # Beyond the threshold (beta z > 20) both are linear; near 0 both curve.
    z = torch.cat([torch.linspace(-0.4, 0.4, 4001), torch.tensor([0.19, 0.21, 0.5, -0.5])]).requires_grad_(True)
    outs = []
    for act in (nn.Softplus(beta=BETA), FusedSoftplus(BETA, compile=compile)):
        h = act(z)
        (dh,) = torch.autograd.grad(h.sum(), z, create_graph=True)
        (d2h,) = torch.autograd.grad(dh.sum(), z)
        outs.append((h.detach(), dh.detach(), d2h))
    (h0, d0, dd0), (h1, d1, dd1) = outs
    torch.testing.assert_close(h1, h0, rtol=1e-6, atol=1e-8)
    torch.testing.assert_close(d1, d0, rtol=1e-6, atol=1e-7)
    torch.testing.assert_close(dd1, dd0, rtol=1e-4, atol=1e-3)  # beta s (1 - s) peaks at beta / 4 = 25
    assert dd0.abs().max() > 20  # the second derivative was really exercised


def eikonal_step(model: nn.Module, x: torch.Tensor):
    sdf, feature, grad = model.sdf_and_gradient(x, create_graph=True)
    loss = sdf.abs().mean() + ((grad.norm(dim=-1) - 1) ** 2).mean() + feature.square().mean()
    params = torch.autograd.grad(loss, list(model.parameters()), allow_unused=True)
    flat = torch.cat([p.reshape(-1) for p in params if p is not None])
    return sdf.detach(), grad.detach(), flat


@pytest.mark.parametrize("name", TINY_GEOMETRIES)
def test_geometry_with_fused_softplus_matches_native(name):
    native, fused = perturbed_pair(lambda impl: tiny_geometry(name, ComputePolicy(fused_softplus=impl == "fused")),
                                   "native", "fused")
    # the policy puts FusedSoftplus everywhere nn.Softplus was
    assert not any(isinstance(m, nn.Softplus) for m in fused.modules())
    assert any(isinstance(m, FusedSoftplus) for m in fused.modules())
    x = torch.rand(2048, 3) * 1.6 - 0.8
    s0, g0, p0 = eikonal_step(native, x)
    s1, g1, p1 = eikonal_step(fused, x)
    torch.testing.assert_close(s1, s0, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(g1, g0, rtol=1e-4, atol=1e-5)
    assert float((p1 - p0).norm() / p0.norm()) < 1e-4


@pytest.mark.parametrize("name", TINY_GEOMETRIES)
def test_fused_under_bf16_autocast_matches_native_under_bf16(name):
    """Under bf16, in the SDF MLPs and in the plain MLPs of the grid and hybrid decoders."""
    native, fused = perturbed_pair(
        lambda impl: tiny_geometry(name, ComputePolicy(hidden_precision="bf16", fused_softplus=impl == "fused")),
        "native", "fused")
    x = torch.rand(2048, 3) * 1.6 - 0.8
    s0, g0, p0 = eikonal_step(native, x)
    s1, g1, p1 = eikonal_step(fused, x)
    assert s1.dtype == torch.float32 and g1.dtype == torch.float32
    # Both round to bf16, at different points (fused: its derivatives from z in fp32, its output in the next
    # layer's dtype; native: bf16 arithmetic), so they agree within bf16's tolerance, not bit for bit.
    rel = lambda a, b: float((a - b).norm() / b.norm())
    assert rel(s1, s0) < 0.01 and rel(g1, g0) < 0.03 and rel(p1, p0) < 0.1


def test_without_gradients_it_is_the_native_softplus():
    z = torch.randn(1000) * 0.05
    with torch.no_grad():
        assert torch.equal(FusedSoftplus(BETA)(z.requires_grad_(True)), nn.Softplus(beta=BETA)(z))
    assert torch.equal(FusedSoftplus(BETA)(z.detach()), nn.Softplus(beta=BETA)(z.detach()))


def test_a_failed_compile_is_one_clear_error(monkeypatch):
    from ncsdf.kernels import softplus

    def broken_compile(fn, dynamic, options):
        def run(*args):
            raise OSError("cc1plus: not found\n(long compiler log)")
        return run

    monkeypatch.setattr(softplus.torch, "compile", broken_compile)
    act = FusedSoftplus(BETA)
    act.kernels = softplus.kernel_set(compiled=True)  # fresh, so the patched compiler builds its kernels
    with pytest.raises(RuntimeError, match=r"could not build its 'act' kernel \(OSError: cc1plus: not found\).*compute=exact"):
        act(torch.randn(8, requires_grad=True))


@pytest.mark.parametrize("compile", [False, True])
@pytest.mark.parametrize("z_dtype,out_dtype", [(torch.float32, torch.bfloat16), (torch.bfloat16, torch.float32)])
def test_a_change_of_precision_inside_the_kernel(compile, z_dtype, out_dtype):
    """FusedSoftplus(z, out_dtype) (how the bf16 MLPs pass from the fp32 input layer to bf16 and back to the
    fp32 output layer, with no separate cast pass): its values and first and second derivatives, each in the
    dtype autograd expects (d/dz in z's dtype), against nn.Softplus in fp64 on the same z."""
    z0 = torch.cat([torch.linspace(-0.1, 0.1, 2001), torch.tensor([0.19, 0.21, 0.5, -0.5])]).to(z_dtype)
    weight = torch.linspace(0.5, 1.5, z0.numel(), dtype=torch.float64)  # a non-uniform upstream gradient
    outs = []
    for act, dtype in ((nn.Softplus(beta=BETA), torch.float64),
                       (lambda z: FusedSoftplus(BETA, compile=compile)(z, out_dtype), z_dtype)):
        z = z0.to(dtype).requires_grad_(True)
        h = act(z)
        (dh,) = torch.autograd.grad((h.double() * weight).sum(), z, create_graph=True)
        (d2h,) = torch.autograd.grad((dh.double() * weight).sum(), z)
        outs.append((h, dh, d2h))
    (h0, d0, dd0), (h1, d1, dd1) = outs
    assert h1.dtype == out_dtype and d1.dtype == z_dtype and dd1.dtype == z_dtype
    # bf16 keeps 8 bits: one rounding of each result (2^-9 relative), at most a few near zero crossings
    torch.testing.assert_close(h1.double(), h0.detach(), rtol=8e-3, atol=1e-5)
    torch.testing.assert_close(d1.double(), d0.detach(), rtol=8e-3, atol=1e-3)
    torch.testing.assert_close(dd1.double(), dd0, rtol=8e-3, atol=0.1)  # beta s (1 - s) w peaks near 37
    assert dd0.abs().max() > 20


@pytest.mark.parametrize("compile,dtype", [(False, torch.float64), (True, torch.float32), (True, torch.bfloat16)])
def test_the_fused_accumulation_equals_the_two_passes_it_replaces(compile, dtype):
    """In the second backward z's two gradients (through the first backward's gate and through h) are summed
    inside one kernel; asked for a graph of that backward, the module sums them as two passes (gate, then add).
    Both give the same gradient of z, and in fp64 the one nn.Softplus gives."""
    torch.manual_seed(0)
    z0 = torch.randn(4096, dtype=torch.float64) * 0.05
    up = torch.rand(4096, dtype=torch.float64) + 0.5  # weights: the loss reads h and its derivative unevenly

    def z_gradient(act, dtype, graph):
        z = z0.to(dtype).requires_grad_(True)
        h = act(z)
        (dh,) = torch.autograd.grad((h.double() * up).sum(), z, create_graph=True)
        loss = (h.double() * up).square().sum() + (dh.double() * up).square().sum()
        (dz,) = torch.autograd.grad(loss, z, create_graph=graph)
        return dz.detach().double()

    fused = FusedSoftplus(BETA, compile=compile)
    one_pass, two_passes = z_gradient(fused, dtype, False), z_gradient(fused, dtype, True)
    if dtype == torch.bfloat16:  # two roundings against one: within bf16's spacing of the larger term
        torch.testing.assert_close(one_pass, two_passes, rtol=2 ** -7, atol=2 ** -7 * float(two_passes.abs().max()))
    else:
        torch.testing.assert_close(one_pass, two_passes, rtol=1e-6, atol=1e-9)
    if dtype == torch.float64:
        torch.testing.assert_close(one_pass, z_gradient(nn.Softplus(beta=BETA), dtype, False), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
def test_the_saved_sigmoid_keeps_the_slope_where_the_exponential_underflows(dtype):
    """v = sigmoid(-beta |z|), negated for z < 0: far out on either side (exp(-beta |z|) underflows to 0) the
    slope is still exactly 1 or 0 and the curvature 0 (below 1e-27 on the positive side, v's floor); at z = 0
    the slope is 1/2 and the curvature beta / 4; in between both are nn.Softplus's (fp64, on the same z)."""
    z = torch.tensor([-10.0, -1.0, -0.3, -0.05, 0.0, 0.05, 0.3, 1.0, 10.0], dtype=dtype, requires_grad=True)
    act = FusedSoftplus(BETA, compile=False)
    (slope,) = torch.autograd.grad(act(z).sum(), z, create_graph=True)
    (curvature,) = torch.autograd.grad(slope.sum(), z)
    z64 = z.detach().double().requires_grad_(True)
    (slope64,) = torch.autograd.grad(nn.Softplus(beta=BETA)(z64).sum(), z64, create_graph=True)
    (curvature64,) = torch.autograd.grad(slope64.sum(), z64)
    assert (slope[0], slope[4], slope[-1]) == (0.0, 0.5, 1.0)
    assert curvature[0] == 0.0 and curvature[4] == BETA / 4 and 0.0 <= curvature[-1] < 1e-27
    rtol = 2 ** -7 if dtype == torch.bfloat16 else 1e-6
    torch.testing.assert_close(slope.detach().double(), slope64.detach(), rtol=rtol, atol=1e-27)
    # above nn.Softplus's threshold (beta z > 20) its curvature is 0, this one's sigmoid's: below 1e-10 there
    torch.testing.assert_close(curvature.double(), curvature64, rtol=rtol, atol=1e-10)
    torch.testing.assert_close(act(z).detach(), nn.Softplus(beta=BETA)(z.detach()), rtol=rtol, atol=1e-9)


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
def test_it_keeps_one_fp32_tensor_of_z_size_and_not_z(dtype):
    """Autograd keeps v (z's size, at least fp32: under bf16 too, for the slope's precision) for the
    derivatives, not z, which is freed with the forward's other temporaries."""
    z = (torch.randn(64, 32) * 0.05).to(dtype).requires_grad_(True)
    saved = []
    with torch.autograd.graph.saved_tensors_hooks(lambda t: saved.append(t) or t, lambda t: t):
        FusedSoftplus(BETA, compile=False)(z)
    assert len(saved) == 1
    assert saved[0].shape == z.shape and saved[0].dtype == torch.float32
    assert saved[0].data_ptr() != z.data_ptr()
