"""NeuSSystem.backward: backward only into the trainable parameters (the only path).

The SDF gradient is taken w.r.t. a leaf holding the sample points, so a plain `loss.backward()` also
computes that leaf's gradient through the encodings and the grid's trilinear weights, which nothing uses.
Passing the parameters as the backward's inputs prunes those paths: the parameter gradients must be
bit-identical to the plain backward's, and the sample-point leaf must get no gradient."""

from __future__ import annotations

import copy

import pytest
import torch
from hydra.utils import instantiate

from ncsdf.systems.neus import NeuSSystem
from ncsdf.train import run
from tests.conftest import compose_config


def record_sample_leaves(geometry: torch.nn.Module) -> list[torch.Tensor]:
    """Wrap `geometry.forward` to keep the inputs that are autograd leaves (the SDF gradient's points)."""
    leaves, forward = [], geometry.forward

    def recording(x):
        if x.requires_grad and x.grad_fn is None:
            leaves.append(x)
        return forward(x)

    geometry.forward = recording
    return leaves


def one_backward(system: NeuSSystem, batch: dict, plain: bool) -> dict[str, torch.Tensor]:
    """One loss's backward: the system's own (into the parameters) or, `plain`, `loss.backward()`."""
    torch.manual_seed(1)  # the same stratified jitter for both systems
    losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
    if plain:
        losses["total"].backward()
    else:
        system.backward(losses["total"])
    return losses


@pytest.mark.parametrize("overrides", [
    ["geometry=mlp", "nc=off", "sampler=random"],
    ["geometry=grid", "nc=off", "sampler=random"],
    ["geometry=hybrid", "nc=on"],  # the default: f_n in stage 2, texture-gated
    ["geometry=hybrid", "nc=off", "sampler=random", "system.lambda_smooth=0.005", "depth=on"],
])
def test_parameter_gradients_equal_the_plain_backwards(overrides):
    cfg = compose_config(["dataset=analytic/tiny", "size=tiny", "schedule=smoke"] + overrides)
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    torch.manual_seed(0)
    pruned = instantiate(cfg.system)
    if hasattr(pruned, "set_stage"):
        pruned.set_stage(2)
    plain = copy.deepcopy(pruned)
    batch = dm.training_batch(5, 10)
    leaves = {}
    for name, system in (("plain", plain), ("pruned", pruned)):
        leaves[name] = record_sample_leaves(system.geometry)
        one_backward(system, batch, plain=name == "plain")
    assert leaves["plain"] and len(leaves["plain"]) == len(leaves["pruned"])
    assert all(x.grad is not None for x in leaves["plain"])  # what the plain backward computes for nothing
    assert all(x.grad is None for x in leaves["pruned"])
    trained = 0
    for (name, p), q in zip(plain.named_parameters(), pruned.parameters()):
        assert (p.grad is None) == (q.grad is None), name
        if p.grad is not None:
            assert torch.equal(p.grad, q.grad), name
            trained += int(bool(p.grad.abs().sum() > 0))
    assert trained >= 6  # geometry, colour, density (and f_n) did receive gradients


def test_training_backpropagates_through_the_systems_backward(tiny_cfg, monkeypatch):
    calls = []
    original = NeuSSystem.backward

    def counting(self, loss, *args, **kwargs):
        calls.append(loss.requires_grad)
        return original(self, loss, *args, **kwargs)

    monkeypatch.setattr(NeuSSystem, "backward", counting)
    run(tiny_cfg(["~eval", "callbacks.mesh_export=null", "schedule.max_steps=3", "schedule.val_every=1000"]))
    assert calls == [True, True, True]
