# @package _global_
# Quick CPU schedule: a short run that finishes on a laptop-class CPU.
schedule:
  stage2_start: 800      # 40% of the run in stage 1
  max_steps: 2000
  rays_per_batch: 512
  lr: 1.0e-3
  warmup_steps: 100
  lr_final_ratio: 0.05
  cos_anneal_steps: 0
  n_samples: 32
  n_importance: 32
  up_sample_steps: 4
  val_every: 500
  checkpoint_every: 500
  val_chunk: 8192
  mesh_resolution: 192
# CPU-sized networks (widths are our choice; the paper gives only layer counts).
geometry:
  hidden_dim: 128
system:
  color:
    hidden_dim: 64
