#!/usr/bin/env bash
# Why normal compensation costs F-score at the quick-schedule budget: variants of the Ours row
# (hybrid + IPS + nc=on, 1200 steps, switch at 300) on the synthetic room, one run each
# (~10-11 min per run on 2 CPU cores), then one summary table and a per-region breakdown.
#
#   OUT=multirun/nc_investigation bash benchmarks/nc_investigation.sh
#   VARIANTS="identity gate" PRIORS=unbiased bash benchmarks/nc_investigation.sh   # a subset
#
# Variants (all overrides of `+row=ours`):
#   identity   max_angle 0: f_n outputs the identity, so only the code path and random stream differ
#              from Hybrid+IPS (the control)
#   paper      the paper's stage 2: f_n(x, v, n_sdf, F_g), lr 1e-3, no texture gate
#   vn         f_n(v, n_sdf) only;  v: f_n(v) only
#   lr1e-4     f_n at a tenth of the learning rate
#   gate       texture-gated compensation (system.texture_gate=0.2, the default)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-multirun/nc_investigation}
VARIANTS=${VARIANTS:-identity paper vn v lr1e-4 gate}
PRIORS=${PRIORS:-unbiased biased}
# The variants as measured: all but `gate` with the gate off (the paper's stage 2).
UNGATED=system.texture_gate=null
declare -A OVERRIDES=(
    [identity]="$UNGATED system.compensation.max_angle_deg=0"
    [paper]="$UNGATED"
    [vn]="$UNGATED system.compensation.inputs=[view,normal]"
    [v]="$UNGATED system.compensation.inputs=[view]"
    [lr1e-4]="$UNGATED system.compensation_lr=1e-4"
    [gate]="system.texture_gate=0.2"
)
runs=()
for priors in $PRIORS; do
    dataset=synthetic/room; [ "$priors" = unbiased ] && dataset=synthetic/room_unbiased
    for variant in $VARIANTS; do
        dir="$OUT/${priors}_${variant}"
        # shellcheck disable=SC2086
        python launch.py +row=ours dataset="$dataset" trainer.enable_progress_bar=false ${OVERRIDES[$variant]} hydra.run.dir="$dir"
        runs+=("$dir")
    done
done
python -c "from pathlib import Path; from ncsdf.sweep import write_summary; print(write_summary(Path('$OUT')))"
python benchmarks/region_breakdown.py "${runs[@]}" | tee "$OUT/regions.jsonl"
cat "$OUT/summary.md"
