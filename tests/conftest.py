"""Shared fixtures: Hydra composition of the project's conf/ and small overrides for fast runs; the small geometries
that the model tests compare."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from ncsdf.config_dir import CONFIG_DIR as CONF_DIR

# A small network and a short schedule, so a CPU fit takes well under a minute.
TINY_OVERRIDES = [
    "dataset=analytic/tiny",
    "geometry=mlp",
    "sampler=random",
    "nc=off",
    "geometry.num_layers=3",
    "geometry.hidden_dim=64",
    "geometry.feature_dim=32",
    "geometry.skip_layers=[]",
    "system.color.hidden_dim=64",
    "schedule=smoke",
    "trainer.enable_progress_bar=false",
]


def compose_config(overrides: list[str] | None = None):
    """Compose conf/config.yaml with overrides, outside a Hydra app."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides or []))


TINY_GEOMETRIES = ("grid", "hybrid", "mlp")


def tiny_geometry(name: str, **options):
    """A small geometry of each kind (the MLP with a skip layer); `options` go to its constructor (precision,
    Softplus, linear kernel)."""
    from ncsdf.models.geometry import MLPGeometry
    from ncsdf.models.grid import GridGeometry
    from ncsdf.models.hybrid import HybridGeometry

    if name == "mlp":
        return MLPGeometry(num_layers=4, hidden_dim=64, feature_dim=16, skip_layers=(2,), **options)
    if name == "grid":
        return GridGeometry(min_resolution=4, max_resolution=16, feature_dim=16, hidden_dim=32, **options)
    if name == "hybrid":
        return HybridGeometry(hidden_dim=64, smooth_dim=16, max_resolution=16, decoder_hidden_dim=32, feature_dim=16,
                              **options)
    raise ValueError(f"no tiny geometry {name!r}; one of {TINY_GEOMETRIES}")


def perturbed_pair(build: Callable[[str], torch.nn.Module], a: str, b: str):
    """build(a) moved off its initial sphere (so every layer's curvature matters), and build(b) with the same
    weights: two settings of one switch compared on equal parameters."""
    torch.manual_seed(0)
    first = build(a)
    with torch.no_grad():
        for p in first.parameters():
            p.add_(0.05 * torch.randn_like(p))
    second = build(b)
    second.load_state_dict(first.state_dict())
    return first, second


@pytest.fixture
def tiny_cfg(tmp_path):
    def make(extra: list[str] | None = None):
        return compose_config(TINY_OVERRIDES + [f"run_dir={tmp_path / 'run'}", "logger=csv"] + list(extra or []))

    return make
