"""Every option of every config group composes, and the model parts instantiate from it."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from tests.conftest import CONF_DIR, compose_config

GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name not in {"hydra", "experiment", "row"})


def group_options(group: str) -> list[str]:
    root = CONF_DIR / group
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.yaml"))


CASES = [(g, o) for g in GROUPS for o in group_options(g)]


def test_the_groups_the_core_needs_exist():
    for group in ("geometry", "sampler", "nc", "schedule", "logger", "dataset"):
        assert group in GROUPS
    assert "mlp" in group_options("geometry") and "random" in group_options("sampler") and "off" in group_options("nc")


@pytest.mark.parametrize("group,option", CASES, ids=[f"{g}={o}" for g, o in CASES])
def test_every_group_option_composes(group, option):
    cfg = compose_config([f"{group}={option}"])
    OmegaConf.to_container(cfg, resolve=True)  # every interpolation resolves
    assert cfg.system._target_.startswith("ncsdf.systems.")


@pytest.mark.parametrize("option", group_options("geometry"))
def test_geometry_options_instantiate_a_system(option):
    cfg = compose_config([f"geometry={option}"])
    system = instantiate(cfg.system)
    assert system.geometry.feature_dim == cfg.geometry.feature_dim


def test_plain_neus_row_is_a_command_line_override():
    cfg = compose_config(["system.lambda_n=0"])
    system = instantiate(cfg.system)
    assert system.hparams.lambda_n == 0


ROWS = {
    "mlp_baseline": ("mlp", "RandomPixelSampler", "NeuSSystem"),
    "grid_baseline": ("grid", "RandomPixelSampler", "NeuSSystem"),
    "hybrid": ("hybrid", "RandomPixelSampler", "NeuSSystem"),
    "mlp_ips": ("mlp", "InformativePixelSampler", "NeuSSystem"),
    "hybrid_ips": ("hybrid", "InformativePixelSampler", "NeuSSystem"),
    "ours": ("hybrid", "InformativePixelSampler", "NCSDFSystem"),
}


@pytest.mark.parametrize("row", sorted(ROWS))
def test_each_ablation_row_selects_its_three_designs(row):
    geometry, sampler, system = ROWS[row]
    cfg = compose_config([f"+row={row}"])
    assert cfg.geometry._target_.split(".")[-1].lower().startswith(geometry)
    assert cfg.sampler._target_.endswith(sampler)
    assert cfg.system._target_.endswith(system)
    assert ("stage_switch" in cfg.callbacks) == (system == "NCSDFSystem")


def test_ablation_experiment_sweeps_the_six_rows():
    cfg = OmegaConf.load(CONF_DIR / "experiment" / "ablation.yaml")
    assert set(cfg.hydra.sweeper.params["+row"].split(",")) == set(ROWS)
