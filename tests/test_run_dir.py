"""The run directory module (names, loading a finished run, scoring its meshes) and the benchmark scripts, run as
thin clients on one finished tiny run (the analyses of a finished run: tests/test_analysis.py)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from conftest import TINY_OVERRIDES, json_lines
from ncsdf import run_dir as rd
from ncsdf.data.scene import SceneError
from ncsdf.eval.io import load_mesh
from ncsdf.systems.ncsdf import NCSDFSystem

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_benchmark(name: str):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_run_writes_the_files_the_module_names(finished_run):
    for name in (rd.CONFIG, rd.MESH, rd.METRICS, rd.TEXTURE_PREVIEW):
        assert (finished_run / name).is_file(), name
    assert rd.checkpoint_path(finished_run).is_file()
    assert rd.periodic_mesh_path(finished_run, 2).is_file()
    steps = [info["step"] for info, _ in rd.exported_meshes(finished_run)]
    assert steps == [2, 4]  # the final mesh.ply and step 4's export are one entry
    with pytest.raises(SceneError, match="already holds the outputs of an earlier run"):
        rd.refuse_to_overwrite(finished_run, resuming=False)
    rd.refuse_to_overwrite(finished_run, resuming=True)
    saved = OmegaConf.load(finished_run / rd.CONFIG)  # the run records what `auto` chose (compute.resolve_config)
    assert saved.hidden_precision in ("fp32", "bf16")
    assert saved.compute == {"_target_": "ncsdf.compute.ComputePolicy.build", "mode": "fast",
                             "hidden_precision": saved.hidden_precision, "accelerator": saved.trainer.accelerator}
    assert saved.system.compute == saved.compute  # the policy the system was built with


def test_load_run_restores_the_trained_system_and_scores_like_the_run(finished_run):
    loaded = rd.load_run(finished_run)
    assert isinstance(loaded.system, NCSDFSystem) and loaded.system.current_stage == 2
    state = torch.load(rd.checkpoint_path(finished_run), weights_only=False)["state_dict"]
    for key, value in loaded.system.state_dict().items():
        assert torch.equal(value, state[key]), key
    recorded = json.loads((finished_run / rd.METRICS).read_text())
    rescored = loaded.evaluate(load_mesh(finished_run / rd.MESH)).metrics
    assert rescored["fscore"] == pytest.approx(recorded["fscore"], abs=1e-12)
    assert rescored["acc"] == pytest.approx(recorded["acc"], abs=1e-12)


def test_load_run_of_a_folder_that_is_not_a_run(tmp_path):
    with pytest.raises(SceneError, match="config_resolved.yaml: missing"):
        rd.load_run(tmp_path)


def test_benchmarks_run_on_a_finished_run(finished_run, capsys):
    run_arg = str(finished_run)
    load_benchmark("step_profile").main(["--run", run_arg, "--steps", "1", "--warmup", "0", "--val-chunks", "1024"])
    load_benchmark("eval_speed").main(["--run", run_arg, "--repeats", "1"])
    rows = json_lines(capsys.readouterr().out)
    evaluation = rows.pop()
    assert evaluation["protocol"] == "visibility" and evaluation["fscore"] == evaluation["fscore_in_metrics_json"]
    assert [r["stage"] for r in rows if "stage" in r] == [1, 2]
    assert any("validation_view_s" in r for r in rows)


def test_benchmarks_that_build_from_config(capsys):
    load_benchmark("step_profile").main(TINY_OVERRIDES + ["--steps", "1", "--warmup", "0"])
    (result,) = load_benchmark("train_speed").main(TINY_OVERRIDES + ["schedule.n_samples=8", "schedule.n_importance=8",
                                                                     "--steps", "2", "--warmup", "0", "--rays", "64"])
    rows = json_lines(capsys.readouterr().out)
    assert any(r.get("stage") == 1 for r in rows)
    assert result["steps"] == 2 and np.isfinite(result["median_ms"])
    assert len(result["step_ms"]) == 2 and abs(result["median_ms"] - float(np.median(result["step_ms"]))) <= 0.1
    faults = result["minor_page_faults"]
    assert len(faults) == 2 and all(f is None or f >= 0 for f in faults)
    reference = result["reference_gflops"]
    assert reference["dtype"] == "float32" and reference["before"] > 0 and reference["after"] > 0
    steal = result["cpu_steal_fraction"]
    assert steal is None or 0.0 <= steal <= 1.0


def test_train_speed_steal_fraction_reads_the_steal_counter():
    steal_fraction = load_benchmark("train_speed").steal_fraction
    before = [100, 0, 50, 800, 0, 0, 0, 50, 0, 0]
    after = [160, 0, 70, 820, 0, 0, 0, 150, 0, 0]  # 200 ticks, of which 100 stolen
    assert steal_fraction(before, after) == 0.5
    assert steal_fraction(before, before) is None and steal_fraction(None, after) is None


def test_step_profile_counts_the_ops_of_the_forward_and_the_backward(capsys):
    """The op counter sees a known computation's ops, backward included; the script prints a step's counts."""
    counter = load_benchmark("step_profile").OpCounter()
    w = torch.randn(4, 3, requires_grad=True)
    with counter:
        loss = (torch.randn(5, 4) @ w).square().sum()
        loss.backward()
    assert counter.computing["mm"] == 2  # the forward's product and w's gradient (the input takes none)
    assert counter.computing["pow"] + counter.computing["mul"] >= 2 and counter.views >= 1  # square, its derivative; t()
    load_benchmark("step_profile").main(TINY_OVERRIDES + ["--steps", "1", "--warmup", "0", "--count-ops"])
    (counts,) = [r for r in json_lines(capsys.readouterr().out) if "computing_ops" in r]
    # the backward's products: render and losses alone dispatch 4 mm (the SDF gradient's; the layers are addmm), 28 with it
    assert counts["stage"] == 1 and counts["most_called"]["mm"] >= 12
    assert counts["computing_ops"] >= sum(counts["most_called"].values()) and counts["view_ops"] > 0


def test_step_profile_records_each_matrix_product_and_its_flops(capsys):
    """The matmul recorder sees a known computation's products, backward included, with their dtypes, shapes and
    operands' layouts; the floor counts their FLOPs exactly; the script prints a step's floor."""
    profile = load_benchmark("step_profile")
    recorder = profile.MatmulRecorder()
    w = torch.randn(512, 256, requires_grad=True)
    with recorder:
        (torch.randn(1024, 512) @ w).square().sum().backward()  # forward 1024x512 @ 512x256; w's gradient 512x1024 @ 1024x256
        torch.addmm(torch.zeros(256).bfloat16(), torch.randn(128, 512).bfloat16(), torch.randn(512, 256).bfloat16())
    assert sum(recorder.calls.values()) == 3
    assert recorder.calls[("mm", "float32", (1024, 512), (512, 256), (False, False))] == 1
    assert recorder.calls[("mm", "float32", (512, 1024), (1024, 256), (True, False))] == 1  # x.t() @ grad: x transposed
    floor = profile.matmul_floor(recorder.calls, repeats=1)
    assert floor["products"] == 3 and floor["matmul_floor_ms"] >= 0
    # 2 m k n per product: 0.268 GFLOP for each fp32 one, 0.034 for the bf16 one
    assert floor["gflop_by_dtype"] == {"float32": 0.537, "bfloat16": 0.034}
    profile.main(TINY_OVERRIDES + ["--steps", "1", "--warmup", "0", "--matmul-floor"])
    (row,) = [r for r in json_lines(capsys.readouterr().out) if "matmul_floor_ms" in r]
    assert row["stage"] == 1 and row["products"] >= 12 and row["gflop_by_dtype"]["float32"] > 0


def test_step_ab_benchmark_alternates_two_configs(capsys):
    """A switch that leaves the training values bit-identical (the validation chunk) leaves both systems' losses
    equal after training turns; a switch that changes the values (bf16 hidden layers) does not. Data, schedule and
    the machine group (process-wide) cannot differ between A and B."""
    common = ["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "--steps", "2", "--warmup", "1"]
    load_benchmark("step_ab").main(["system.val_chunk=1024", "", "--fresh-batches"] + common)
    load_benchmark("step_ab").main(["hidden_precision=fp32", "hidden_precision=bf16"] + common)
    same, changed = json_lines(capsys.readouterr().out)
    assert same["a_ms"] > 0 and same["b_ms"] > 0 and same["b"] == [] and same["fresh_batches"]
    assert same["a_loss_last"] == same["b_loss_last"]
    shared, total = map(int, same["weights_shared"].split("/"))
    assert shared == total > 0  # B started from all of A's weights
    with pytest.raises(SystemExit, match="same data and schedule"):
        load_benchmark("step_ab").main(["", "schedule.rays_per_batch=64"] + common)
    with pytest.raises(SystemExit, match="machine group"):
        load_benchmark("step_ab").main(["", "machine.flush_denormals=false"] + common)
    assert changed["a_loss_last"] != changed["b_loss_last"]


def test_step_ab_benchmark_refreshes_the_up_sampling_cache_and_reports_means(capsys):
    common = ["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "--steps", "3", "--warmup", "0"]
    load_benchmark("step_ab").main(["", "upsampling=cached upsampling.resolution=8 upsampling.refresh_every=2"] + common)
    (row,) = json_lines(capsys.readouterr().out)
    assert row["a_mean_ms"] > 0 and row["b_mean_ms"] > 0 and row["b_over_a_mean"] > 0
    assert row["a_loss_last"] != row["b_loss_last"]  # B's samples were placed from its (refreshed) cache


def test_memory_growth_benchmark_reports_each_interval():
    rows = load_benchmark("memory_growth").main(TINY_OVERRIDES + ["--steps", "2", "--every", "1"])
    assert [r["step"] for r in rows] == [0, 1, 2]
    assert all(r["resident_mb"] > 50 for r in rows)  # a torch process holds well over 50 MiB


def test_train_speed_keeps_going_past_a_config_that_fails(capsys):
    """With --keep-going a row whose config fails (the MLP has no grid levels to override) prints its error and the
    next row is still timed; the exit status says that one failed. Without it the failure stops the script."""
    args = ["geometry.num_levels=4", "size=tiny", "--rows", "mlp_baseline,grid_baseline", "--steps", "1", "--warmup", "0",
            "--rays", "32"]
    with pytest.raises(SystemExit, match="1 of 2 configs failed: .*row=mlp_baseline"):
        load_benchmark("train_speed").main([*args, "--keep-going"])
    failed, timed = json_lines(capsys.readouterr().out)
    assert "+row=mlp_baseline" in failed["overrides"] and "num_levels" in failed["error"]
    assert "+row=grid_baseline" in timed["overrides"] and timed["steps"] == 1 and timed["median_ms"] > 0
    with pytest.raises(Exception, match="num_levels"):
        load_benchmark("train_speed").main(args)


def test_matmul_floor_records_the_onednn_linear_as_the_product_it_replaces():
    """`--matmul-floor` counts the same GFLOP whether a bf16 layer's product runs as addmm (`F.linear` under bf16
    autocast) or as the hidden layers' kernel (oneDNN's linear where this CPU takes that path)."""
    from ncsdf.kernels.linear import hidden_linear

    step_profile = load_benchmark("step_profile")
    x = torch.randn(8192, 256, dtype=torch.bfloat16)
    weight, bias = torch.randn(128, 256), torch.randn(128)
    products = {"native": torch.nn.functional.linear, "hidden_linear": hidden_linear}
    floors = {}
    for name, product in products.items():
        with step_profile.MatmulRecorder() as recorder, torch.autocast("cpu", dtype=torch.bfloat16):
            product(x, weight, bias)
        floors[name] = step_profile.matmul_floor(recorder.calls, repeats=1)
    expected = {"bfloat16": round(2 * 8192 * 256 * 128 / 1e9, 3)}
    assert floors["native"]["gflop_by_dtype"] == floors["hidden_linear"]["gflop_by_dtype"] == expected
    assert floors["native"]["products"] == floors["hidden_linear"]["products"] == 1
