"""The run directory module (names, loading a finished run, scoring its meshes) and every benchmark
script, run as a thin client on one finished tiny run."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from conftest import TINY_OVERRIDES, compose_config
from ncsdf import run_dir as rd
from ncsdf.data.scene import SceneError
from ncsdf.eval.io import load_mesh
from ncsdf.systems.ncsdf import NCSDFSystem
from ncsdf.train import run

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A 4-step NC-SDF run on the tiny analytic room with meshes every 2 steps and the switch at 2."""
    out = tmp_path_factory.mktemp("runs") / "tiny"
    cfg = compose_config(TINY_OVERRIDES + [
        f"run_dir={out}", "nc=on", "sampler=ips", "system.compensation.hidden_dim=16",
        "schedule.max_steps=4", "schedule.stage2_start=2", "schedule.val_every=4", "schedule.checkpoint_every=4",
        "schedule.mesh_resolution=32", "callbacks.mesh_export.every_n_steps=2",
        "eval.settings.num_surface_points=4000", "eval.write_pictures=false",
    ])
    assert run(cfg) is not None
    return out


def load_benchmark(name: str):
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def json_lines(text: str) -> list[dict]:
    return [json.loads(line) for line in text.splitlines() if line.startswith("{") and line.endswith("}")]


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
    saved = OmegaConf.load(finished_run / rd.CONFIG)  # the run records what `auto` chose
    assert saved.hidden_precision in ("fp32", "bf16") and saved.softplus in ("native", "fused")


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


def test_benchmarks_run_on_a_finished_run(finished_run, tmp_path, capsys):
    run_arg = str(finished_run)
    load_benchmark("normal_error").main([run_arg, "--every", "8"])
    load_benchmark("mesh_resolution").main([run_arg, "--resolutions", "24"])
    load_benchmark("region_breakdown").main([run_arg])
    load_benchmark("fscore_vs_time").main([run_arg, "--out", str(tmp_path / "f.png")])
    load_benchmark("cross_section").main([run_arg, "--z", "0.0", "--out", str(tmp_path / "c.png")])
    load_benchmark("step_profile").main(["--run", run_arg, "--steps", "1", "--warmup", "0", "--val-chunks", "1024"])
    load_benchmark("upsampling_speed").main(["--run", run_arg, "--turns", "1", "--warmup", "0",
                                             "upsampling.resolution=8", "upsampling.refresh_every=4"])
    load_benchmark("eval_speed").main(["--run", run_arg, "--repeats", "1"])
    rows = json_lines(capsys.readouterr().out)
    evaluation = rows.pop()
    upsampling = rows.pop()
    assert upsampling["resolution"] == 8 and upsampling["refresh_every"] == 4 and upsampling["run"] == run_arg
    assert upsampling["network_ms"] > 0 and upsampling["cache_ms"] > 0 and upsampling["refresh_ms"] > 0
    assert upsampling["probes"] == 0  # the finished run's schedule reads the coarse samples
    assert evaluation["protocol"] == "visibility" and evaluation["fscore"] == evaluation["fscore_in_metrics_json"]
    normal = rows[0]
    assert normal["views"] == 2 and normal["prior_vs_gt_deg"] < 0.05  # the tiny room's priors are exact (float32 acos)
    assert 0.0 < normal["sdf_normal_vs_gt_deg"] < 90.0 and "comp_normal_vs_prior_deg" in normal
    assert rows[1]["resolution"] == 24 and 0.0 <= rows[1]["fscore"] <= 1.0
    assert set(rows[2]) >= {"floor", "wall", "object"} and 0.0 <= rows[2]["fscore"] <= 1.0
    assert [r["stage"] for r in rows if "stage" in r] == [1, 2]
    assert any("validation_view_s" in r for r in rows)
    assert (tmp_path / "f.png").is_file() and (tmp_path / "f.csv").is_file() and (tmp_path / "c.png").is_file()


def test_benchmarks_that_build_from_config(capsys):
    load_benchmark("compensation_capacity").main(["dataset=analytic/tiny", "--steps", "3", "--batch", "256", "--hidden", "16"])
    load_benchmark("step_profile").main(TINY_OVERRIDES + ["--steps", "1", "--warmup", "0"])
    (result,) = load_benchmark("train_speed").main(TINY_OVERRIDES + ["schedule.n_samples=8", "schedule.n_importance=8",
                                                                     "--steps", "2", "--warmup", "0", "--rays", "64"])
    rows = json_lines(capsys.readouterr().out)
    assert rows[0]["scene"] == "analytic_room" and rows[0]["prior_vs_gt_deg"] < 0.05
    assert any(r.get("position_input") is False for r in rows)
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


@pytest.mark.parametrize("geometry", ["mlp", "hybrid"])
def test_forward_gradient_benchmark_matches_autograd(geometry, capsys):
    """The benchmark's forward-mode Jacobian gives autograd's SDF gradient and parameter gradients."""
    load_benchmark("forward_gradient").main([f"geometry={geometry}", "size=tiny", "--points", "300", "--repeats", "1"])
    (row,) = json_lines(capsys.readouterr().out)
    assert row["geometry"] == {"mlp": "MLPGeometry", "hybrid": "HybridGeometry"}[geometry]
    assert row["gradient_max_abs"] > 0.5  # a real gradient, not zeros on both sides
    assert row["gradient_max_abs_diff"] < 1e-4 and row["parameter_grad_max_rel_diff"] < 1e-4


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
    """A bit-identical switch (the backward's pruning) leaves both systems' losses equal after training turns;
    a switch that changes the values (bf16 hidden layers) does not."""
    common = ["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "--steps", "2", "--warmup", "1"]
    load_benchmark("step_ab").main(["system.backward_to_parameters=false", "", "--fresh-batches"] + common)
    load_benchmark("step_ab").main(["hidden_precision=fp32", "hidden_precision=bf16"] + common)
    same, changed = json_lines(capsys.readouterr().out)
    assert same["a_ms"] > 0 and same["b_ms"] > 0 and same["b"] == [] and same["fresh_batches"]
    assert same["a_loss_last"] == same["b_loss_last"]
    shared, total = map(int, same["weights_shared"].split("/"))
    assert shared == total > 0  # B started from all of A's weights
    with pytest.raises(SystemExit, match="same data and schedule"):
        load_benchmark("step_ab").main(["", "schedule.rays_per_batch=64"] + common)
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


def test_upsampling_speed_reads_the_sdf_at_the_configured_probes(capsys):
    load_benchmark("upsampling_speed").main(["--turns", "1", "--warmup", "0", "dataset=analytic/tiny", "schedule=smoke",
                                             "geometry=mlp", "nc=off", "sampler=random", "schedule.up_sample_probes=32",
                                             "upsampling.resolution=8"])
    row = json_lines(capsys.readouterr().out)[-1]
    assert row["probes"] == 32 and row["resolution"] == 8 and row["network_ms"] > 0 and row["cache_ms"] > 0


def test_corner_sum_ab_times_bmm_against_corner_sum_on_the_same_values(capsys):
    """A's renders run the grid's corner sum as torch.bmm, B's as corner_sum: bitwise the same training, so the
    last losses are equal; afterwards the grid uses corner_sum again."""
    from ncsdf.models import grid_encoding
    from ncsdf.models.corner_sum import corner_sum

    benchmark = load_benchmark("corner_sum_ab")
    benchmark.main(["dataset=analytic/tiny", "size=tiny", "schedule=smoke", "geometry=hybrid", "--steps", "2",
                    "--warmup", "1", "--fresh-batches"])
    (row,) = json_lines(capsys.readouterr().out)
    assert benchmark.calls["bmm"] > 0 and benchmark.calls["corner_sum"] > 0
    assert row["a_ms"] > 0 and row["b_ms"] > 0 and row["a_loss_last"] == row["b_loss_last"]
    assert grid_encoding.corner_sum is corner_sum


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


def test_softplus_speed_times_both_implementations_on_the_same_activation():
    rows = load_benchmark("softplus_speed").main(["--rows", "8192", "--width", "64", "--repeats", "1", "--dtype", "fp32"])
    assert [r["softplus"] for r in rows] == ["native", "fused"]
    for r in rows:
        assert r["rows"] == 8192 and r["width"] == 64 and r["dtype"] == "fp32"
        assert min(r["forward_ms"], r["first_backward_ms"], r["second_backward_ms"]) > 0


def test_softplus_speed_times_a_whole_layer_both_ways():
    rows = load_benchmark("softplus_speed").main(["--layer", "--rows", "8192", "--width", "64", "--repeats", "1",
                                                  "--dtype", "bf16"])
    assert [r["softplus"] for r in rows] == ["native", "fused"]
    for r in rows:
        assert r["layer"] and r["rows"] == 8192 and r["dtype"] == "bf16"
        assert min(r["forward_ms"], r["first_backward_ms"], r["second_backward_ms"]) > 0


@pytest.mark.parametrize("relu", [False, True])
def test_linear_speed_times_both_kernels_on_the_same_layer(relu):
    rows = load_benchmark("linear_speed").main(["--rows", "8192", "--width", "64", "--repeats", "1"]
                                               + (["--relu"] if relu else []))
    assert [r["linear_kernel"] for r in rows] == ["onednn", "native"]
    for r in rows:
        assert r["rows"] == 8192 and r["width"] == 64 and r["same_bits"] and r["relu"] is relu
        assert min(r["forward_ms"], r["first_backward_ms"], r["second_backward_ms"]) > 0
    assert not rows[1]["onednn_path"]


def test_matmul_floor_records_the_onednn_linear_as_the_product_it_replaces():
    """`--matmul-floor` counts the same GFLOP whether the bf16 layers' products run as addmm or as oneDNN's linear."""
    from ncsdf.models.linear import hidden_linear

    step_profile = load_benchmark("step_profile")
    x = torch.randn(8192, 256, dtype=torch.bfloat16)
    weight, bias = torch.randn(128, 256), torch.randn(128)
    floors = {}
    for kernel in ("native", "onednn"):
        with step_profile.MatmulRecorder() as recorder:
            hidden_linear(x, weight, bias, kernel)
        floors[kernel] = step_profile.matmul_floor(recorder.calls, repeats=1)
    expected = {"bfloat16": round(2 * 8192 * 256 * 128 / 1e9, 3)}
    assert floors["native"]["gflop_by_dtype"] == floors["onednn"]["gflop_by_dtype"] == expected
    assert floors["native"]["products"] == floors["onednn"]["products"] == 1


def test_gradient_error_is_zero_for_the_exact_path_and_not_for_bf16(finished_run, tmp_path, capsys):
    """Against the exact path, the exact path itself is 0 off to the last bit and bf16 hidden layers are not; a
    finished run's weights load into every config (the same architecture); a missing checkpoint, or one that does
    not fit the config, is one error."""
    common = TINY_OVERRIDES + ["nc=on", "sampler=ips", "system.compensation.hidden_dim=16"]
    checkpoint = rd.checkpoint_path(finished_run)
    exact, bf16 = load_benchmark("gradient_error").main(
        common + ["--config", "compute=exact", "--config", "hidden_precision=bf16", "--checkpoint", str(checkpoint)])
    assert exact["config"] == ["compute=exact"] and bf16["config"] == ["hidden_precision=bf16"]
    assert exact["geometry_error"] == 0.0 and exact["color_error"] == 0.0
    assert all(v == 0.0 for v in exact["per_tensor"].values())
    assert 0.0 < bf16["geometry_error"] < 0.5 and bf16["color_error"] > 0.0
    assert any(name.startswith("compensation.") for name in bf16["per_tensor"])  # stage 2: f_n is trained too
    with pytest.raises(SystemExit, match="no such checkpoint"):
        load_benchmark("gradient_error").main(common + ["--checkpoint", str(tmp_path / "missing.ckpt")])
    with pytest.raises(SystemExit, match="weights fit"):  # a checkpoint of another architecture (f_n's tensors left over)
        load_benchmark("gradient_error").main(TINY_OVERRIDES + ["--checkpoint", str(checkpoint)])
