"""Every option of every config group composes, and the model parts instantiate from it."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from tests.conftest import CONF_DIR, compose_config

GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name not in {"hydra", "experiment", "row", "nc_variant"})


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
    "ours_paper": ("hybrid", "InformativePixelSampler", "NCSDFSystem"),
}


def test_ours_paper_row_is_ours_without_the_texture_gate():
    assert compose_config(["+row=ours"]).system.texture_gate == 0.2
    assert compose_config(["+row=ours_paper"]).system.texture_gate is None


@pytest.mark.parametrize("row", sorted(ROWS))
def test_each_ablation_row_selects_its_three_designs(row):
    geometry, sampler, system = ROWS[row]
    cfg = compose_config([f"+row={row}"])
    assert cfg.geometry._target_.split(".")[-1].lower().startswith(geometry)
    assert cfg.sampler._target_.endswith(sampler)
    assert cfg.system._target_.endswith(system)
    assert ("stage2_start" in cfg.system) == (system == "NCSDFSystem")


def test_ablation_experiment_sweeps_the_seven_rows():
    cfg = OmegaConf.load(CONF_DIR / "experiment" / "ablation.yaml")
    assert set(cfg.hydra.sweeper.params["+row"].split(",")) == set(ROWS)


NC_VARIANTS = {  # variant: (texture_gate, max_angle_deg, inputs, compensation_lr)
    "identity": (None, 0.0, ["position", "view", "normal", "feature"], 1e-3),
    "paper": (None, 45.0, ["position", "view", "normal", "feature"], 1e-3),
    "view_normal": (None, 45.0, ["view", "normal"], 1e-3),
    "view": (None, 45.0, ["view"], 1e-3),
    "slow_lr": (None, 45.0, ["position", "view", "normal", "feature"], 1e-4),
    "gate": (0.2, 45.0, ["position", "view", "normal", "feature"], 1e-3),
}


def test_nc_investigation_sweeps_each_variant_on_both_priors():
    cfg = OmegaConf.load(CONF_DIR / "experiment" / "nc_investigation.yaml")
    params = cfg.hydra.sweeper.params
    assert set(params["+nc_variant"].split(",")) == set(NC_VARIANTS) == set(group_options("nc_variant"))
    assert set(params["dataset"].split(",")) == {"synthetic/room", "synthetic/room_unbiased"}


@pytest.mark.parametrize("variant", sorted(NC_VARIANTS))
def test_each_nc_variant_is_the_ours_row_with_one_change(variant):
    cfg = compose_config(["+experiment=nc_investigation", f"+nc_variant={variant}"])
    assert cfg.system._target_.endswith("NCSDFSystem") and cfg.geometry._target_.endswith("HybridGeometry")
    gate, angle, inputs, lr = NC_VARIANTS[variant]
    c = cfg.system.compensation
    assert (cfg.system.texture_gate, c.max_angle_deg, list(c.inputs), cfg.system.compensation_lr) == (gate, angle, inputs, lr)


# Settings whose value is the very choice of a config option (which scene, which protocol), not a default.
PER_OPTION = {("ICLDataModule", "trajectory"), ("ScanNetDataModule", "scene_id"), ("EvalSettings", "protocol"),
              ("EvalSettings", "points"), ("CSVLogger", "name"), ("TensorBoardLogger", "name")}


def _targets(node, found):
    """(class, {literal key: value}) of every `_target_` node below `node`."""
    if isinstance(node, dict):
        if "_target_" in node:
            literals = {k: v for k, v in node.items() if not k.startswith("_") and not isinstance(v, dict)
                        and not (isinstance(v, str) and "${" in v)}
            found.append((node["_target_"], literals))
        for value in node.values():
            _targets(value, found)
    return found


def test_cpu_size_narrows_the_hybrids_mlp_branch_to_96_and_leaves_the_other_geometries_at_128():
    """size=cpu: the hybrid's MLP branch 96 wide (conf/size_geometry/cpu_hybrid.yaml), every other SDF network 128;
    the other sizes and a command-line width are unaffected."""
    assert compose_config([]).geometry.hidden_dim == 96
    assert compose_config(["+row=ours"]).geometry.hidden_dim == 96
    assert compose_config(["schedule=paper", "size=cpu"]).geometry.hidden_dim == 96
    for overrides in (["geometry=mlp"], ["geometry=grid"], ["+row=mlp_baseline"], ["method=monosdf_grid"]):
        assert compose_config(overrides).geometry.hidden_dim == 128, overrides
    assert compose_config(["geometry.hidden_dim=128"]).geometry.hidden_dim == 128
    assert compose_config(["schedule=paper"]).geometry.hidden_dim == 256  # size=paper: the geometry's own width
    assert compose_config(["size=tiny"]).geometry.hidden_dim == 64


def test_code_defaults_equal_the_yaml_values():
    """One default per setting: where a YAML states a literal value, the class's default is the same."""
    import importlib
    import inspect

    mismatches = []
    for path in sorted(CONF_DIR.rglob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        for target, literals in _targets(node, []):
            module, _, name = target.rpartition(".")
            params = inspect.signature(getattr(importlib.import_module(module), name)).parameters
            for key, value in literals.items():
                default = params[key].default if key in params else inspect.Parameter.empty
                default = list(default) if isinstance(default, tuple) else default
                if default is not inspect.Parameter.empty and default != value and (name, key) not in PER_OPTION:
                    mismatches.append(f"{path.relative_to(CONF_DIR)}: {name}.{key} = {value!r}, code default {default!r}")
    assert not mismatches, "\n".join(mismatches)


@pytest.mark.parametrize("option", group_options("geometry"))
def test_compute_exact_builds_the_single_output_product_and_the_default_the_separate_sdf_row(option):
    """`sdf_head` reaches the SDF networks of the MLP and grid geometries; the hybrid's branch keeps one product."""
    expected = {"mlp": ("separate", "joint"), "grid": ("separate", "joint"), "hybrid": ("joint", "joint")}[option]
    for overrides, head in (([], expected[0]), (["compute=exact"], expected[1])):
        geometry = instantiate(compose_config([f"geometry={option}", *overrides]).system.geometry)
        network = {"mlp": lambda g: g.mlp, "grid": lambda g: g.decoder, "hybrid": lambda g: g.smooth.mlp}[option](geometry)
        assert network.sdf_head == head, (option, overrides)


@pytest.mark.parametrize("option", ["mlp", "grid"])
def test_feature_precision_reaches_the_mlp_and_grid_geometries_and_compute_exact_sets_fp32(option):
    network = {"mlp": lambda g: g.mlp, "grid": lambda g: g.decoder}[option]
    for overrides, mixed in ((["hidden_precision=bf16"], True),  # the default: the hidden layers' precision
                             (["hidden_precision=bf16", "feature_precision=fp32"], False),
                             ([], False),  # fp32 hidden layers (auto on a CPU)
                             (["compute=exact", "hidden_precision=bf16"], False)):
        geometry = instantiate(compose_config([f"geometry={option}", *overrides]).system.geometry)
        assert network(geometry).mixed_features is mixed, (option, overrides)
