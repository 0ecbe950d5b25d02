"""The fused Adam (torch's one-kernel update, compute=fast) against the per-parameter Adam (compute=exact).

Both optimizers are fed the same gradients, step after step, from one training run on the tiny room (the
per-parameter Adam steps the trained system, the fused one a copy of its weights): the fused update must equal the
per-parameter one up to float rounding in every parameter group (hash grid at 10x lr, MLPs, colour, density, f_n).
Feeding the same gradients keeps the comparison about the kernel: two separately trained copies drift apart
by rounding that training amplifies (grid rows with gradients near Adam's eps)."""

from __future__ import annotations

import copy
import dataclasses

import torch
from hydra.utils import instantiate

from tests.conftest import compose_config

STEPS = 6


def shadow_training(overrides: list[str], stage: int | None = None):
    """Train STEPS steps with the per-parameter Adam while a fused Adam steps a copy on the same gradients.
    Returns the system, the copy and the system's weights before training (by parameter name)."""
    cfg = compose_config(["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "compute=exact"] + overrides)
    dm = instantiate(cfg.dataset)
    dm.setup("fit")
    torch.manual_seed(0)
    system = instantiate(cfg.system)
    if stage is not None:
        system.set_stage(stage)
    shadow = copy.deepcopy(system)
    assert not system.compute.fused_adam  # compute=exact: the per-parameter loop
    shadow.compute = dataclasses.replace(system.compute, fused_adam=True)
    plain_opt, fused_opt = system.optimizer(), shadow.optimizer()
    assert plain_opt.defaults["fused"] is None and fused_opt.defaults["fused"] is True
    start = {name: p.detach().clone() for name, p in system.named_parameters()}
    for i in range(STEPS):
        batch = dm.training_batch(i, STEPS)
        losses = system.compute_losses(system.render(batch["rays_o"], batch["rays_d"], training=True), batch)
        plain_opt.zero_grad()
        fused_opt.zero_grad()
        losses["total"].backward()
        for p, q in zip(system.parameters(), shadow.parameters()):
            q.grad = None if p.grad is None else p.grad.clone()
        plain_opt.step()
        fused_opt.step()
    return system, shadow, start


def assert_same_parameters(plain: torch.nn.Module, fused: torch.nn.Module) -> None:
    for (name, p), q in zip(plain.named_parameters(), fused.parameters()):
        torch.testing.assert_close(q, p, rtol=1e-5, atol=1e-7, msg=lambda m, n=name: f"{n}: {m}")


def test_fused_adam_takes_the_default_adams_steps():
    plain, fused, start = shadow_training(["geometry=hybrid", "sampler=random", "nc=off"])
    moved = max(float((p.detach() - start[name]).abs().max()) for name, p in plain.named_parameters())
    assert moved > 1e-2  # the steps did change the weights (the grid at 10x lr: ~0.01 per step)
    assert_same_parameters(plain, fused)


def test_fused_adam_trains_the_compensation_net_as_the_default_does():
    """nc=on in stage 2: f_n in its own group, trained; stage 1: frozen, and the fused kernel leaves it untouched."""
    def compensation_moved(system: torch.nn.Module, start: dict[str, torch.Tensor]) -> list[bool]:
        return [not torch.equal(p, start[name]) for name, p in system.named_parameters() if name.startswith("compensation.")]

    plain, fused, start = shadow_training(["nc=on"], stage=2)
    assert_same_parameters(plain, fused)
    assert all(compensation_moved(plain, start))
    plain, fused, start = shadow_training(["nc=on"], stage=1)
    moved = compensation_moved(plain, start) + compensation_moved(fused, start)
    assert moved and not any(moved)
