# @package _global_
defaults:
  - override /size: paper   # the paper's network widths (size=cpu on the command line still wins)
# Paper schedule (section 4.1): 1024 rays, lr 1e-3 with Adam; ~20k stage-1 + 60-80k stage-2 steps.
schedule:
  stage2_start: 20000      # paper 4.1: ~20k steps in stage 1
  max_steps: 100000
  rays_per_batch: 1024
  lr: 1.0e-3
  warmup_steps: 500
  lr_final_ratio: 0.05
  cos_anneal_steps: 0
  n_samples: 64
  n_importance: 64
  up_sample_probes: 0     # 0: the up-sampling reads the coarse samples (NeuS)
  up_sample_steps: 4
  val_every: 5000
  checkpoint_every: 5000
  val_chunk: 4096
  final_min_inv_s: null   # rising floor of the NeuS sharpness tau (null: off)
  mesh_resolution: 512
