#!/usr/bin/env bash
# The paper's ablation table (Table 3) on the synthetic room, plus normal compensation under
# unbiased priors, at equal steps; then the mean angular error of rendered SDF normals vs GT.
#
#   STEPS=1200 bash benchmarks/ablation.sh          # quick CPU schedule length (~10-14 min per row on 2 cores)
#   ROWS=mlp_baseline,hybrid STEPS=1200 bash benchmarks/ablation.sh   # a subset of the biased rows
#   UNBIASED_ROWS= bash benchmarks/ablation.sh       # skip the unbiased-prior pair
#
# Writes OUT/biased/summary.md, OUT/unbiased/summary.md and OUT/normal_error.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-1200}
STAGE2=${STAGE2:-$((STEPS / 4))}   # as the quick schedule: a quarter of the run in stage 1
ROWS=${ROWS:-mlp_baseline,grid_baseline,hybrid,mlp_ips,hybrid_ips,ours}
UNBIASED_ROWS=${UNBIASED_ROWS-hybrid_ips,ours}
OUT=${OUT:-multirun/ablation_${STEPS}}
COMMON=(schedule.max_steps="$STEPS" stage2_start="$STAGE2" trainer.enable_progress_bar=false
        "hydra.job.config.override_dirname.exclude_keys=[dataset,schedule.max_steps,stage2_start,trainer.enable_progress_bar]")
python launch.py -m +row="$ROWS" dataset=synthetic/room "${COMMON[@]}" hydra.sweep.dir="$OUT/biased"
if [ -n "$UNBIASED_ROWS" ]; then
    python launch.py -m +row="$UNBIASED_ROWS" dataset=synthetic/room_unbiased "${COMMON[@]}" hydra.sweep.dir="$OUT/unbiased"
fi
shopt -s nullglob
python benchmarks/normal_error.py "$OUT"/*/*row=hybrid_ips "$OUT"/*/*row=ours --every 12 | tee "$OUT/normal_error.jsonl"
cat "$OUT"/*/summary.md
