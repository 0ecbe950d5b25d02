"""Shared fixtures: Hydra composition of the project's conf/ and small overrides for fast runs; the small geometries
that the model tests compare; one tiny finished run for the tests that read a run back (run directory, analyses)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

from ncsdf.compute import ComputePolicy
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


def tiny_geometry(name: str, compute: ComputePolicy | None = None, **options):
    """A small geometry of each kind (the MLP with a skip layer), computed as `compute` says (None: exact);
    `options` go to its constructor."""
    from ncsdf.compute import EXACT
    from ncsdf.models.geometry import MLPGeometry
    from ncsdf.models.grid import GridGeometry
    from ncsdf.models.hybrid import HybridGeometry

    if name == "mlp":
        geometry = MLPGeometry(num_layers=4, hidden_dim=64, feature_dim=16, skip_layers=(2,), **options)
    elif name == "grid":
        geometry = GridGeometry(min_resolution=4, max_resolution=16, feature_dim=16, hidden_dim=32, **options)
    elif name == "hybrid":
        geometry = HybridGeometry(hidden_dim=64, smooth_dim=16, max_resolution=16, decoder_hidden_dim=32, feature_dim=16,
                                  **options)
    else:
        raise ValueError(f"no tiny geometry {name!r}; one of {TINY_GEOMETRIES}")
    return (compute or EXACT).apply(geometry)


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


@pytest.fixture(scope="session")
def finished_run(tmp_path_factory) -> Path:
    """A 4-step NC-SDF run on the tiny analytic room with meshes every 2 steps and the switch at 2."""
    from ncsdf.train import run

    out = tmp_path_factory.mktemp("runs") / "tiny"
    cfg = compose_config(TINY_OVERRIDES + [
        f"run_dir={out}", "nc=on", "sampler=ips", "system.compensation.hidden_dim=16",
        "schedule.max_steps=4", "schedule.stage2_start=2", "schedule.val_every=4", "schedule.checkpoint_every=4",
        "schedule.mesh_resolution=32", "callbacks.mesh_export.every_n_steps=2",
        "eval.settings.num_surface_points=4000", "eval.write_pictures=false",
    ])
    assert run(cfg) is not None
    return out


def json_lines(text: str) -> list[dict]:
    """The JSON objects among printed lines (scripts print one per result)."""
    return [json.loads(line) for line in text.splitlines() if line.startswith("{") and line.endswith("}")]
