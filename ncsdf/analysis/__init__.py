"""Analyses of finished runs (`ncsdf-analyze SUBCOMMAND RUN ...`, `ncsdf/analysis/cli.py`): one module per
question a run's metrics.json does not answer (normal error, per-region F-score, cross-sections, F-score
over time, mesh resolution). Runs are loaded through `ncsdf.run_dir`."""
