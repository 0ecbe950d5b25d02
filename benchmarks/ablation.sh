#!/usr/bin/env bash
# The paper's ablation table (Table 3) on the synthetic room, plus normal compensation under
# unbiased priors, at equal steps; then the mean angular error of rendered SDF normals vs GT.
#
#   STEPS=1200 bash benchmarks/ablation.sh          # quick CPU schedule length (~75 min per row set on 2 cores)
#
# Writes OUT/biased/summary.md, OUT/unbiased/summary.md and OUT/normal_error.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-1200}
STAGE2=${STAGE2:-$((STEPS * 5 / 12))}
OUT=${OUT:-multirun/ablation_${STEPS}}
COMMON=(schedule.max_steps="$STEPS" stage2_start="$STAGE2" trainer.enable_progress_bar=false
        "hydra.job.config.override_dirname.exclude_keys=[dataset,schedule.max_steps,stage2_start,trainer.enable_progress_bar]")
python launch.py -m +experiment=ablation dataset=synthetic/room "${COMMON[@]}" hydra.sweep.dir="$OUT/biased"
python launch.py -m +row=hybrid_ips,ours dataset=synthetic/room_unbiased "${COMMON[@]}" hydra.sweep.dir="$OUT/unbiased"
python benchmarks/normal_error.py "$OUT"/biased/*row=hybrid_ips "$OUT"/biased/*row=ours \
    "$OUT"/unbiased/*row=hybrid_ips "$OUT"/unbiased/*row=ours --every 12 | tee "$OUT/normal_error.jsonl"
cat "$OUT/biased/summary.md" "$OUT/unbiased/summary.md"
