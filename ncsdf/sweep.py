"""Hydra callback that writes a multirun's summary: per method over seeds (ncsdf/tables.py) and per job."""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from ncsdf.eval.report import COLUMNS as METRIC_COLUMNS
from ncsdf.run_dir import MESH, mesh_info_path
from ncsdf.tables import find_runs, summary

log = logging.getLogger(__name__)

COLUMNS = tuple(key for key, _ in METRIC_COLUMNS)


def collect(sweep_dir: Path) -> list[dict]:
    """One row per job directory of a sweep: the overrides that differ between jobs, and the job's
    metrics (blank if it failed)."""
    runs = find_runs([sweep_dir])
    common = set.intersection(*(set(r.overrides) for r in runs)) if runs else set()
    rows = []
    for run in runs:
        row = {"job": str(run.path.relative_to(sweep_dir)),
               "overrides": " ".join(o for o in run.overrides if o not in common)}
        row.update({k: (run.metrics or {}).get(k, "") for k in COLUMNS})
        info_file = mesh_info_path(run.path / MESH)
        row["train_seconds"] = json.loads(info_file.read_text()).get("train_seconds", "") if info_file.is_file() else ""
        rows.append(row)
    return rows


def write_summary(sweep_dir: Path) -> Path | None:
    """summary.md (per method: mean ± std over seeds, paired effects; then one row per job),
    summary.csv (per method) and jobs.csv (per job)."""
    rows = collect(sweep_dir)
    if not rows:
        return None
    runs = find_runs([sweep_dir])
    (sweep_dir / "summary.csv").write_text(summary(runs, fmt="csv"))
    with (sweep_dir / "jobs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    fmt = lambda v: f"{v:.3f}" if isinstance(v, float) else str(v)
    header = "| job | overrides | " + " | ".join(COLUMNS) + " | train s |"
    lines = [header, "|" + "---|" * (len(COLUMNS) + 3)]
    lines += ["| " + " | ".join([r["job"], r["overrides"]] + [fmt(r[k]) for k in COLUMNS] + [fmt(r["train_seconds"])]) + " |" for r in rows]
    (sweep_dir / "summary.md").write_text(summary(runs) + "\nJobs:\n\n" + "\n".join(lines) + "\n")
    log.info("sweep summary: %s", sweep_dir / "summary.md")
    return sweep_dir / "summary.md"


class SweepSummary(Callback):
    """Writes `<sweep dir>/summary.md`, `summary.csv` and `jobs.csv` when a multirun ends."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        write_summary(sweep_dir)
        wandb_cfg = (config.get("logger") or {}).get("wandb")
        if wandb_cfg is not None and (sweep_dir / "summary.csv").is_file():
            from ncsdf.loggers import log_sweep_table
            from ncsdf.tables import group_runs, method_rows

            header, rows = method_rows(group_runs(find_runs([sweep_dir])))
            log_sweep_table(wandb_cfg.get("project", "ncsdf"), sweep_dir.as_posix(), header, rows,
                            wandb_cfg.get("mode", "auto"))
