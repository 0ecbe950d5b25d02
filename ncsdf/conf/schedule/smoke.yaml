# @package _global_
defaults:
  - override /size: tiny
# Smoke test: a minute on a CPU, to check that the whole pipeline runs (on the synthetic room its 200 steps
# of the tiny networks give no usable surface: F-score 0.000 in fp32, docs/results.md "A CPU with AVX512-BF16").
schedule:
  stage2_start: 100      # half the run in stage 1
  max_steps: 200
  rays_per_batch: 256
  lr: 2.0e-3
  warmup_steps: 20
  lr_final_ratio: 0.1
  cos_anneal_steps: 0
  n_samples: 24
  n_importance: 16
  up_sample_probes: 0     # 0: the up-sampling reads the coarse samples (NeuS)
  up_sample_steps: 2
  val_every: 100
  checkpoint_every: 100
  val_chunk: 2048         # rays per validation chunk on CPU: 8192 is ~3x slower (cache-bound), 512 no faster
  final_min_inv_s: null   # rising floor of the NeuS sharpness tau (null: off)
  mesh_resolution: 64
