"""Shared fixtures: Hydra composition of the project's conf/ and small overrides for fast runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"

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


@pytest.fixture
def tiny_cfg(tmp_path):
    def make(extra: list[str] | None = None):
        return compose_config(TINY_OVERRIDES + [f"run_dir={tmp_path / 'run'}", "logger=csv"] + list(extra or []))

    return make
