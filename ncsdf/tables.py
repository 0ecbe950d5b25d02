"""Tables over many runs: mean and standard deviation over seeds per method, the paired effect of each
design with a 95% t interval over the shared seeds, and the mean over scenes (paper Table 1 layout).

Used by the sweep summary (`ncsdf/sweep.py`) and the `ncsdf-table DIR...` command.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import OmegaConf
from scipy import stats

from ncsdf.eval.report import COLUMNS as METRIC_COLUMNS
from ncsdf.run_dir import CONFIG, METRICS

METRICS_SHOWN = tuple(key for key, _ in METRIC_COLUMNS)
# The paper's Table 3 rows in its order, with its names (`+row=` option: name).
ROW_NAMES = {
    "mlp_baseline": "MLP(baseline)",
    "grid_baseline": "Grid(baseline)",
    "hybrid": "Hybrid",
    "mlp_ips": "MLP+IPS",
    "hybrid_ips": "Hybrid+IPS",
    "ours": "Ours",
    "ours_paper": "Ours (paper stage 2)",
}
# The paper's Table 1 methods in its order (`method=` presets, conf/method/: name); a run's key is its `+row=`
# or else its `method=` override.
METHOD_NAMES = {
    "neus": "NeuS",
    "volsdf": "VolSDF",
    "monosdf_mlp": "MonoSDF-MLP",
    "monosdf_grid": "MonoSDF-Grid",
    "neuris": "NeuRIS",
    "ncsdf": "NC-SDF (ours)",
}
NAMES = {**METHOD_NAMES, **ROW_NAMES}
# Paired effects: (design row, its baseline row). The last one is our texture gate against the paper's stage 2.
EFFECTS = (("hybrid", "mlp_baseline"), ("mlp_ips", "mlp_baseline"), ("hybrid_ips", "hybrid"),
           ("ours", "hybrid_ips"), ("ours_paper", "hybrid_ips"), ("ours", "ours_paper"))


@dataclass
class RunRecord:
    """One run directory: its identity (row, seed, scene, overrides) and metrics (None if it failed)."""

    path: Path
    overrides: list[str]
    row: str | None
    seed: int | None
    scene: str | None
    metrics: dict | None = None
    error: str | None = None

    @property
    def method(self) -> str:
        """The overrides that name the method: all but the seed."""
        return " ".join(o for o in self.overrides if not o.lstrip("+").startswith("seed=")) or "(defaults)"


@dataclass
class Group:
    """The runs of one method (and scene)."""

    key: str
    runs: list[RunRecord] = field(default_factory=list)

    @property
    def finished(self) -> list[RunRecord]:
        return [r for r in self.runs if r.metrics is not None]

    @property
    def failed(self) -> list[RunRecord]:
        return [r for r in self.runs if r.metrics is None]

    def stat(self, metric: str) -> tuple[float, float, int]:
        """(mean, sample standard deviation, n) of a metric over the finished runs."""
        values = [float(r.metrics[metric]) for r in self.finished if metric in r.metrics]
        if not values:
            return math.nan, math.nan, 0
        return statistics.fmean(values), statistics.stdev(values) if len(values) > 1 else math.nan, len(values)


def read_overrides(run: Path) -> list[str]:
    """The command-line overrides Hydra recorded for a run (empty outside a Hydra app)."""
    path = run / ".hydra" / "overrides.yaml"
    return [str(o) for o in OmegaConf.load(path)] if path.is_file() else []


def read_run(run: Path) -> RunRecord:
    """A run directory as a record; a missing or errored metrics.json makes it a failed run."""
    overrides = read_overrides(run)
    config = OmegaConf.load(run / CONFIG) if (run / CONFIG).is_file() else None
    named = lambda key: next((o.split("=", 1)[1] for o in overrides if o.lstrip("+").startswith(f"{key}=")), None)
    row = named("row") or named("method")
    seed = int(config.seed) if config is not None and "seed" in config else None
    metrics, error = None, "no metrics.json (the job failed or did not finish)"
    if (run / METRICS).is_file():
        payload = json.loads((run / METRICS).read_text())
        if "error" in payload:
            error = payload["error"]
        else:
            metrics, error = payload, None
    scene = (metrics or {}).get("scene")
    if scene is None and config is not None:
        dataset = config.get("dataset", {})
        scene = str(dataset.get("scene_id") or dataset.get("_target_", "")).split(".")[-1] or None
        if dataset.get("params") is not None:  # synthetic rooms: their generator seed tells them apart
            scene = f"synthetic_room_seed{dataset.params.get('seed', 0)}"
    return RunRecord(run, overrides, row, seed, scene, metrics, error)


def find_runs(paths: list[Path]) -> list[RunRecord]:
    """Every run directory at or below the given paths (a run holds `.hydra/` or `config_resolved.yaml`); sweep
    job folders may nest, since an override value with a slash (dataset=analytic/tiny) splits the folder name."""
    runs = []
    for path in paths:
        path = Path(path)
        if not path.is_dir():
            raise FileNotFoundError(f"{path}: not a directory")
        candidates = [path] if (path / CONFIG).is_file() or (path / ".hydra").is_dir() else sorted(
            p for p in path.rglob("*") if p.is_dir() and ((p / CONFIG).is_file() or (p / ".hydra").is_dir()))
        runs += [read_run(p) for p in candidates]
    return runs


def group_runs(runs: list[RunRecord], by: str = "row", per_scene: bool = False) -> dict[str, Group]:
    """Groups keyed by row (paper order) or by the overrides minus the seed; optionally also by scene."""
    groups: dict[str, Group] = {}
    for run in runs:
        key = run.row if by == "row" and run.row is not None else run.method
        if per_scene:
            key = f"{key}|{run.scene}"
        groups.setdefault(key, Group(key)).runs.append(run)
    order = list(NAMES)
    return dict(sorted(groups.items(), key=lambda kv: (order.index(kv[0].split("|")[0])
                                                       if kv[0].split("|")[0] in order else len(order), kv[0])))


def paired_effect(design: Group, baseline: Group, metric: str = "fscore") -> dict | None:
    """Mean difference design - baseline over the seeds (and scenes) both finished, with a 95% t interval."""
    base = {(r.seed, r.scene): float(r.metrics[metric]) for r in baseline.finished}
    diffs = [float(r.metrics[metric]) - base[(r.seed, r.scene)] for r in design.finished if (r.seed, r.scene) in base]
    if not diffs:
        return None
    mean = statistics.fmean(diffs)
    if len(diffs) < 2:
        return {"mean": mean, "low": math.nan, "high": math.nan, "n": len(diffs)}
    half = stats.t.ppf(0.975, len(diffs) - 1) * statistics.stdev(diffs) / math.sqrt(len(diffs))
    return {"mean": mean, "low": mean - half, "high": mean + half, "n": len(diffs)}


def _name(key: str) -> str:
    return NAMES.get(key, key)


def _cell(mean: float, std: float, fmt: str) -> str:
    if math.isnan(mean):
        return "-"
    return f"{mean:.3f}" if math.isnan(std) else (f"{mean:.3f} $\\pm$ {std:.3f}" if fmt == "latex" else f"{mean:.3f} ± {std:.3f}")


def render(rows: list[list[str]], header: list[str], fmt: str) -> str:
    if fmt == "csv":
        import csv
        import io

        out = io.StringIO()
        csv.writer(out).writerows([header] + rows)
        return out.getvalue()
    if fmt == "latex":
        lines = ["\\begin{tabular}{l" + "c" * (len(header) - 1) + "}", " & ".join(header) + " \\\\", "\\hline"]
        lines += [" & ".join(r) + " \\\\" for r in rows]
        return "\n".join(lines + ["\\end{tabular}"]) + "\n"
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def method_rows(groups: dict[str, Group]) -> tuple[list[str], list[list]]:
    """(header, rows) of the method table as numbers: name, mean and std of every metric, n, failed runs."""
    header = ["method"] + [f"{m}_{s}" for m in METRICS_SHOWN for s in ("mean", "std")] + ["n", "failed"]
    rows = []
    for key, group in groups.items():
        numbers = [v for m in METRICS_SHOWN for v in group.stat(m)[:2]]
        failed = ", ".join(f"{r.path.name}: {r.error}" for r in group.failed) or "-"
        rows.append([_name(key)] + numbers + [len(group.finished), failed])
    return header, rows


def method_table(groups: dict[str, Group], fmt: str = "md") -> str:
    """One row per method: mean ± std of every metric over its runs, n, and its failed runs."""
    _, numeric = method_rows(groups)
    k = len(METRICS_SHOWN)
    rows = [[r[0]] + [_cell(r[1 + 2 * i], r[2 + 2 * i], fmt) for i in range(k)] + [str(r[1 + 2 * k]), r[2 + 2 * k]]
            for r in numeric]
    return render(rows, ["method"] + list(METRICS_SHOWN) + ["n", "failed"], fmt)


def effects_table(groups: dict[str, Group], metric: str = "fscore", fmt: str = "md") -> str:
    """The paired effect of each design against its baseline, where both rows are present."""
    header = ["effect", f"mean {metric} difference", "95% interval", "pairs", "interval excludes 0"]
    rows = []
    for design, baseline in EFFECTS:
        if design in groups and baseline in groups:
            e = paired_effect(groups[design], groups[baseline], metric)
            if e is None:
                continue
            interval = "-" if math.isnan(e["low"]) else f"[{e['low']:+.3f}, {e['high']:+.3f}]"
            excludes = "-" if math.isnan(e["low"]) else ("yes" if e["low"] > 0 or e["high"] < 0 else "no (within noise)")
            rows.append([f"{_name(design)} - {_name(baseline)}", f"{e['mean']:+.3f}", interval, str(e["n"]), excludes])
    return render(rows, header, fmt) if rows else ""


def scene_table(runs: list[RunRecord], by: str = "row", metric: str = "fscore", fmt: str = "md") -> str:
    """Paper Table 1 layout: one column per scene (mean over seeds) and the mean over scenes."""
    groups = group_runs([r for r in runs if r.metrics is not None], by, per_scene=True)
    scenes = sorted({key.split("|", 1)[1] for key in groups})
    methods = list(dict.fromkeys(key.split("|", 1)[0] for key in groups))
    rows = []
    for method in methods:
        means = [groups[f"{method}|{s}"].stat(metric)[0] if f"{method}|{s}" in groups else math.nan for s in scenes]
        overall = statistics.fmean(means) if means and not any(math.isnan(m) for m in means) else math.nan
        rows.append([_name(method)] + [_cell(m, math.nan, fmt) for m in means] + [_cell(overall, math.nan, fmt)])
    return render(rows, ["method"] + scenes + ["mean"], fmt)


def summary(runs: list[RunRecord], by: str = "row", fmt: str = "md") -> str:
    """Method table, paired effects and (with several scenes) the per-scene table; `csv` gives the
    method table alone (one table per file)."""
    groups = group_runs(runs, by)
    parts = [method_table(groups, fmt)]
    if fmt == "csv":
        return parts[0]
    effects = effects_table(groups, fmt=fmt)
    if effects:
        parts.append(effects)
    if len({r.scene for r in runs if r.metrics is not None}) > 1:
        parts.append(scene_table(runs, by, fmt=fmt))
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ncsdf-table", description="Tables over run and sweep directories: "
                                     "mean ± std over seeds per method, paired effects with 95% t intervals, "
                                     "mean over scenes.")
    parser.add_argument("dirs", nargs="+", type=Path, help="run or sweep directories")
    parser.add_argument("--by", choices=["row", "overrides"], default="row", help="group by ablation row or by overrides")
    parser.add_argument("--format", choices=["md", "csv", "latex"], default="md")
    args = parser.parse_args(argv)
    try:
        runs = find_runs(args.dirs)
    except FileNotFoundError as exc:
        print(f"ncsdf-table: error: {exc}", file=sys.stderr)
        return 2
    if not runs:
        print(f"ncsdf-table: error: no run directories under {', '.join(map(str, args.dirs))}", file=sys.stderr)
        return 2
    print(summary(runs, args.by, args.format), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
