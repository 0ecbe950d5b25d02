# @package _global_
# Quick CPU schedule: `python launch.py` on the synthetic room on 2 CPU cores, about half the time of the earlier
# 1200-step schedule for the same F-score (docs/results.md).
schedule:
  stage2_start: 250      # 25% of the run in stage 1 (paper: ~20k of 80k-100k steps)
  max_steps: 1000       # 1200 scored within noise of it (docs/results.md, "A faster default run")
  rays_per_batch: 512
  lr: 1.0e-3
  warmup_steps: 83
  lr_final_ratio: 0.05
  cos_anneal_steps: 0
  n_samples: 12          # rendered coarse samples; 16 (with up_sample_probes=0): 1.15x the step, the same F-score (docs/results.md, "Up-sampling probes")
  n_importance: 8        # 16: 1.4-1.9x the step, no better F-score (docs/results.md, "A faster default run")
  up_sample_probes: 64    # the up-sampling reads the SDF at 64 depths per ray (cheap from upsampling=cached), not at the 12 rendered ones; 0: at those (NeuS)
  up_sample_steps: 2
  val_every: 1000
  checkpoint_every: 1000
  val_chunk: 2048         # rays per validation chunk on CPU: 8192 is ~3x slower (cache-bound), 512 no faster
  final_min_inv_s: 200.0   # rising floor of the NeuS sharpness tau (null: off)
  mesh_resolution: 160
