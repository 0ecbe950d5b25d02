"""Every option of every config group composes, and the model parts instantiate from it."""

from __future__ import annotations

import pytest
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import nn

import ncsdf.compute as compute_module
from ncsdf.compute import ComputePolicy
from ncsdf.kernels.softplus import FusedSoftplus
from ncsdf.models.mlp import MLP, SDFMLP
from tests.conftest import CONF_DIR, compose_config

GROUPS = sorted(p.name for p in CONF_DIR.iterdir() if p.is_dir() and p.name not in {"hydra", "experiment", "row", "nc_variant"})
# Groups inside another group's folder, selected by a defaults entry of their own (`optional size/width@_global_:
# ${size}_${geometry}` in config.yaml), not options of the folder's group.
NESTED_GROUPS = ("size/width",)


def group_options(group: str) -> list[str]:
    root = CONF_DIR / group
    nested = [CONF_DIR / g for g in NESTED_GROUPS if g != group]
    return sorted(str(p.relative_to(root).with_suffix("")) for p in root.rglob("*.yaml")
                  if not any(n in p.parents for n in nested))


CASES = [(g, o) for g in GROUPS for o in group_options(g)]


def test_the_groups_the_core_needs_exist():
    for group in ("geometry", "sampler", "nc", "schedule", "logger", "dataset", "compute", "machine", "upsampling"):
        assert group in GROUPS
    assert "mlp" in group_options("geometry") and "random" in group_options("sampler") and "off" in group_options("nc")


def test_each_size_width_is_selected_by_its_size_and_geometry():
    """A size/width option `SIZE_GEOMETRY` names a size and a geometry, and composing those two applies it."""
    assert "optional size/width@_global_: ${size}_${geometry}" in (CONF_DIR / "config.yaml").read_text()
    options = group_options("size/width")
    assert options and not any(o.startswith("width") for o in group_options("size"))
    for option in options:
        size, geometry = option.split("_", 1)
        assert size in group_options("size") and geometry in group_options("geometry"), option
        cfg = compose_config([f"size={size}", f"geometry={geometry}"])
        width = OmegaConf.load(CONF_DIR / "size" / "width" / f"{option}.yaml")
        for key, value in OmegaConf.to_container(width).items():
            for sub, v in value.items():
                assert cfg[key][sub] == v, (option, key, sub)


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
              ("EvalSettings", "points"), ("CSVLogger", "name"), ("ComputePolicy.build", "mode")}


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
    """size=cpu: the hybrid's MLP branch 96 wide (conf/size/width/cpu_hybrid.yaml), every other SDF network 128;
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
    """One default per setting: where a YAML states a literal value, the class's (or factory's) default is the same."""
    import inspect

    from hydra.utils import get_object

    mismatches = []
    for path in sorted(CONF_DIR.rglob("*.yaml")):
        node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
        for target, literals in _targets(node, []):
            obj = get_object(target)  # a class, a function or a classmethod (ComputePolicy.build)
            name = obj.__qualname__
            params = inspect.signature(obj).parameters
            for key, value in literals.items():
                default = params[key].default if key in params else inspect.Parameter.empty
                default = list(default) if isinstance(default, tuple) else default
                if default is not inspect.Parameter.empty and default != value and (name, key) not in PER_OPTION:
                    mismatches.append(f"{path.relative_to(CONF_DIR)}: {name}.{key} = {value!r}, code default {default!r}")
    assert not mismatches, "\n".join(mismatches)


# ---- how the numbers are computed: compute=fast|exact, hidden_precision, upsampling ----------------------------
def networks(module: nn.Module) -> list[nn.Module]:
    """Every MLP and SDF MLP inside `module` (the networks that read the compute policy)."""
    return [m for m in module.modules() if isinstance(m, (MLP, SDFMLP))]


def softplus_modules(module: nn.Module) -> list[nn.Module]:
    return [m for m in module.modules() if isinstance(m, (nn.Softplus, FusedSoftplus))]


SDF_NETWORK = {"mlp": lambda g: g.mlp, "grid": lambda g: g.decoder, "hybrid": lambda g: g.smooth.mlp}


@pytest.mark.parametrize("option", group_options("geometry"))
@pytest.mark.parametrize("compiler", [True, False], ids=["compiler", "no_compiler"])
def test_compute_fast_with_bf16_fuses_every_sdf_softplus_where_a_compiler_exists(option, compiler, monkeypatch):
    """`compute=fast hidden_precision=bf16`: one policy (bf16 layers, bf16 feature rows, fused Adam, and the fused
    Softplus where torch.compile can build kernels) held by the system and every network in it; every Softplus of
    the geometry is then the fused one. fp32 layers or compute=exact keep nn.Softplus everywhere."""
    monkeypatch.setattr(compute_module, "kernel_compiler", lambda device_type=None: compiler)
    system = instantiate(compose_config([f"geometry={option}", "compute=fast", "hidden_precision=bf16"]).system)
    assert system.compute == ComputePolicy(hidden_precision="bf16", fused_softplus=compiler, mixed_features=True,
                                           fused_adam=True)
    nets = networks(system)
    assert len(nets) >= 3 and all(net.compute is system.compute for net in nets)  # geometry, colour, f_n
    assert system.compensation.mlp in nets  # nc=on (the default method): f_n reads the policy too
    activations = softplus_modules(system.geometry)
    assert activations and all(isinstance(m, FusedSoftplus) is compiler for m in activations), activations
    for overrides in (["compute=fast", "hidden_precision=fp32"], ["compute=exact", "hidden_precision=bf16"]):
        system = instantiate(compose_config([f"geometry={option}", *overrides]).system)
        assert not any(isinstance(m, FusedSoftplus) for m in system.modules()), overrides
        assert softplus_modules(system.geometry), overrides
        assert all(net.compute is system.compute for net in networks(system)), overrides


@pytest.mark.parametrize("mode, fused, cached", [("fast", True, True), ("exact", False, False)])
def test_compute_exact_gives_the_per_parameter_adam_and_the_network_up_sampling_and_fast_the_fused_and_cached(
        mode, fused, cached):
    system = instantiate(compose_config([f"compute={mode}", "geometry=mlp", "nc=off", "hidden_precision=fp32"]).system)
    assert system.compute == ComputePolicy.build(mode, "fp32")
    optimizer = system.optimizer()
    assert optimizer.param_groups and all(bool(group["fused"]) is fused for group in optimizer.param_groups)
    assert (system.upsampling_cache is not None) is cached


@pytest.mark.parametrize("option", ["mlp", "grid"])
def test_bf16_feature_rows_come_with_compute_fast_and_bf16_layers_only(option):
    """The MLP and grid geometries' feature rows are a bf16 product under compute=fast with bf16 hidden layers;
    fp32 layers and compute=exact (even with bf16 layers) keep them fp32."""
    for overrides, mixed, mixed_features in ((["hidden_precision=bf16"], True, True),
                                             (["hidden_precision=fp32"], False, False),
                                             (["compute=exact", "hidden_precision=bf16"], True, False)):
        system = instantiate(compose_config([f"geometry={option}", *overrides]).system)
        network = SDF_NETWORK[option](system.geometry)
        assert (network.compute.mixed, network.compute.mixed_features) == (mixed, mixed_features), (option, overrides)


@pytest.mark.parametrize("option", group_options("geometry"))
def test_only_the_hybrids_branch_multiplies_all_output_rows_at_once(option):
    """The MLP and grid geometries' SDF row is a product of its own (the eikonal gradient skips the feature rows),
    on both compute modes; the hybrid's branch, whose features the decoder differentiates, keeps one product."""
    for mode in ("fast", "exact"):
        geometry = instantiate(compose_config([f"geometry={option}", f"compute={mode}"]).system.geometry)
        assert SDF_NETWORK[option](geometry).joint_output is (option == "hybrid"), (option, mode)


TOP_LEVEL_SCALARS = {"seed", "hidden_precision", "ckpt_path", "output_root", "run_dir"}
TOP_LEVEL_GROUPS = {"dataset", "system", "callbacks", "eval", "geometry", "sampler", "upsampling", "density", "size",
                    "schedule", "logger", "trainer", "compute", "machine"}
MACHINE_KEYS = {"threads", "flush_denormals", "keep_freed_memory"}  # process settings: they change no value
# Switches the one compute policy replaced: no config may set them anywhere.
REMOVED_SWITCHES = {"softplus", "softplus_impl", "linear_kernel", "grid_interpolation", "sdf_head",
                    "feature_precision", "float32_matmul_precision", "fused_adam", "backward_to_parameters", "sparse"}


def _keys(node, path=()):
    """Every (path, key) below a config container."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield path, key
            yield from _keys(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _keys(value, (*path, i))


SETTINGS_CASES = ([[], ["compute=exact"], ["compute=fast"], ["schedule=paper"], ["size=tiny"]]
                  + [[f"+row={r}"] for r in group_options("row")] + [[f"method={m}"] for m in group_options("method")])


@pytest.mark.parametrize("overrides", SETTINGS_CASES, ids=[" ".join(o) or "default" for o in SETTINGS_CASES])
def test_the_only_speed_settings_are_compute_hidden_precision_and_upsampling(overrides):
    """The top level holds exactly these scalars and groups; `compute` holds only its target, mode and the
    top-level hidden_precision; the process settings live in `machine` alone; no removed switch is left anywhere."""
    cfg = compose_config(overrides)
    assert set(cfg) == TOP_LEVEL_SCALARS | TOP_LEVEL_GROUPS
    scalars = {k for k, v in cfg.items() if not isinstance(v, (DictConfig, ListConfig)) and k not in TOP_LEVEL_GROUPS}
    assert scalars == TOP_LEVEL_SCALARS
    compute = OmegaConf.to_container(cfg.compute, resolve=False)
    assert compute == {"_target_": "ncsdf.compute.ComputePolicy.build", "mode": compute["mode"],
                       "hidden_precision": "${hidden_precision}", "accelerator": "${trainer.accelerator}"}
    assert compute["mode"] in ("fast", "exact") and cfg.hidden_precision in ("auto", "fp32", "bf16")
    assert set(cfg.machine) == MACHINE_KEYS
    assert OmegaConf.to_container(cfg.system, resolve=False)["compute"] == "${compute}"
    container = OmegaConf.to_container(cfg, resolve=False)
    container.pop("machine")
    left = [(".".join(map(str, path)), key) for path, key in _keys(container)
            if key in REMOVED_SWITCHES or key in MACHINE_KEYS]
    assert not left, left


def test_compute_and_upsampling_offer_exactly_their_two_options():
    assert group_options("compute") == ["exact", "fast"]
    assert group_options("upsampling") == ["cached", "network"]
    assert group_options("machine") == ["default"]


def test_no_model_constructor_takes_a_precision_or_kernel_flag():
    """The models are the plain computation: how it runs comes from the compute policy, never a constructor."""
    import importlib
    import inspect
    import pkgutil

    import ncsdf.models

    forbidden = ("precision", "softplus_impl", "kernel", "interpolation")
    checked, flagged = set(), []
    for info in pkgutil.iter_modules(ncsdf.models.__path__):
        module = importlib.import_module(f"ncsdf.models.{info.name}")
        for name, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__:
                continue
            checked.add(name)
            for parameter in inspect.signature(cls).parameters:
                if any(word in parameter for word in forbidden):
                    flagged.append(f"{module.__name__}.{name}({parameter})")
    assert {"MLP", "SDFMLP", "MLPGeometry", "GridGeometry", "HybridGeometry", "ColorNet", "NormalCompensation",
            "MultiResGrid"} <= checked, checked
    assert not flagged, flagged
