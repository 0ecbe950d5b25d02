"""ncsdf-table and the sweep summary on hand-made run directories with known means, deviations and
paired differences, including a failed job."""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pytest
from scipy import stats

from ncsdf.sweep import write_summary
from ncsdf.tables import find_runs, group_runs, main, paired_effect

# F-scores by (row, seed); hybrid_ips seed 2 has no metrics.json (a failed job).
F = {("mlp_baseline", 0): 0.40, ("mlp_baseline", 1): 0.44, ("mlp_baseline", 2): 0.42,
     ("hybrid_ips", 0): 0.50, ("hybrid_ips", 1): 0.47,
     ("ours", 0): 0.60, ("ours", 1): 0.58, ("ours", 2): 0.64}


def make_run(root: Path, name: str, row: str, seed: int, fscore: float | None, scene: str = "room_a") -> Path:
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text(f"- +row={row}\n- seed={seed}\n")
    (run / "config_resolved.yaml").write_text(f"seed: {seed}\ndataset:\n  _target_: x.Room\n")
    if fscore is not None:
        metrics = {"acc": 0.05, "comp": 0.07, "prec": fscore, "recall": fscore, "fscore": fscore, "chamfer": 0.06,
                   "normal_consistency": 0.9, "scene": scene, "protocol": "visibility"}
        (run / "metrics.json").write_text(json.dumps(metrics))
    return run


@pytest.fixture
def sweep(tmp_path) -> Path:
    root = tmp_path / "sweep"
    for i, (row, seed) in enumerate(sorted({*F, ("hybrid_ips", 2)})):
        make_run(root, f"{i}_+row={row},dataset=analytic/tiny,seed={seed}", row, seed, F.get((row, seed)))  # nested, as Hydra names it
    return root


def test_means_deviations_and_failed_jobs(sweep):
    groups = group_runs(find_runs([sweep]))
    assert list(groups) == ["mlp_baseline", "hybrid_ips", "ours"]  # the paper's order
    mean, std, n = groups["mlp_baseline"].stat("fscore")
    assert (mean, n) == (pytest.approx(0.42), 3) and std == pytest.approx(0.02)
    mean, std, n = groups["hybrid_ips"].stat("fscore")
    assert (mean, n) == (pytest.approx(0.485), 2) and std == pytest.approx(statistics.stdev([0.50, 0.47]))
    assert [r.seed for r in groups["hybrid_ips"].failed] == [2]


def test_paired_effect_is_a_t_interval_over_the_shared_seeds(sweep):
    groups = group_runs(find_runs([sweep]))
    effect = paired_effect(groups["ours"], groups["hybrid_ips"])
    diffs = [0.60 - 0.50, 0.58 - 0.47]  # seed 2 of hybrid_ips failed: only seeds 0 and 1 pair
    half = stats.t.ppf(0.975, 1) * statistics.stdev(diffs) / math.sqrt(2)
    assert effect["n"] == 2 and effect["mean"] == pytest.approx(0.105)
    assert (effect["low"], effect["high"]) == (pytest.approx(0.105 - half), pytest.approx(0.105 + half))


def test_command_prints_markdown_csv_and_latex(sweep, capsys):
    assert main([str(sweep)]) == 0
    out = capsys.readouterr().out
    assert "| MLP(baseline) | 0.050 ± 0.000 | 0.070 ± 0.000 | 0.420 ± 0.020 | 0.420 ± 0.020 | 0.420 ± 0.020 |" in out
    assert "no metrics.json" in out and "Ours - Hybrid+IPS" in out and "| 2 |" in out
    assert main([str(sweep), "--format", "csv"]) == 0
    assert capsys.readouterr().out.splitlines()[0].startswith("method,acc,comp")
    assert main([str(sweep), "--format", "latex"]) == 0
    assert "\\begin{tabular}" in capsys.readouterr().out
    assert main([str(sweep / "missing")]) == 2


def test_mean_over_scenes_in_the_table_1_layout(tmp_path, capsys):
    for scene, values in (("room_a", (0.4, 0.6)), ("room_b", (0.5, 0.7))):
        for seed, value in enumerate(values):
            make_run(tmp_path, f"{scene}_{seed}", "ours", seed, value, scene)
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| method | room_a | room_b | mean |" in out and "| Ours | 0.500 | 0.600 | 0.550 |" in out


def test_sweep_summary_has_the_method_table_and_the_jobs(sweep):
    write_summary(sweep)
    text = (sweep / "summary.md").read_text()
    assert "| Ours | " in text and "Ours - Hybrid+IPS" in text and "| job | overrides |" in text
    assert (sweep / "summary.csv").read_text().splitlines()[0].startswith("method,")
    assert len((sweep / "jobs.csv").read_text().splitlines()) == 1 + 9


def test_sweep_logs_its_table_to_wandb_in_the_sweeps_group(sweep, monkeypatch):
    import wandb
    from omegaconf import OmegaConf

    from ncsdf.sweep import SweepSummary

    calls = {}

    class FakeRun:
        def log(self, data):
            calls["log"] = data

        def finish(self):
            calls["finished"] = True

    def fake_init(**kwargs):
        calls["init"] = kwargs
        return FakeRun()

    monkeypatch.setattr(wandb, "init", fake_init)
    config = OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}},
                               "logger": {"wandb": {"project": "p", "mode": "disabled"}}})
    SweepSummary().on_multirun_end(config)
    assert calls["init"]["group"] == sweep.as_posix() and calls["init"]["name"] == "summary"
    table = calls["log"]["sweep/summary"]
    assert table.columns[:3] == ["method", "acc_mean", "acc_std"] and calls["finished"]
    ours = next(row for row in table.data if row[0] == "Ours")
    assert ours[table.columns.index("fscore_mean")] == pytest.approx(statistics.fmean([0.60, 0.58, 0.64]))
    assert (sweep / "summary.md").is_file()


def test_multirun_jobs_are_grouped_by_sweep_and_named_by_row_and_seed(tmp_path):
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from omegaconf import OmegaConf

    from conftest import CONF_DIR
    from hydra import compose, initialize_config_dir
    from ncsdf.loggers import hydra_run_identity

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=["+row=hybrid_ips", "seed=2"], return_hydra_config=True)
    assert hydra_run_identity() == (None, None)  # outside a multirun
    OmegaConf.set_struct(cfg, False)
    cfg.hydra.mode = RunMode.MULTIRUN
    cfg.hydra.sweep.dir = str(tmp_path / "sweep")
    cfg.hydra.job.num = 4
    HydraConfig.instance().set_config(cfg)
    try:
        assert hydra_run_identity() == ((tmp_path / "sweep").as_posix(), "hybrid-ips-s2")
    finally:
        HydraConfig.instance().cfg = None


def test_the_texture_gate_is_paired_against_the_papers_stage_2(tmp_path, capsys):
    for seed, (ours, paper) in enumerate(((0.60, 0.57), (0.62, 0.60), (0.66, 0.62))):
        make_run(tmp_path, f"ours_{seed}", "ours", seed, ours)
        make_run(tmp_path, f"paper_{seed}", "ours_paper", seed, paper)
    assert main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| Ours - Ours (paper stage 2) | +0.030 |" in out and "| yes |" in out  # diffs 0.03, 0.02, 0.04
