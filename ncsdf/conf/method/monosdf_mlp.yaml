# @package _global_
# MonoSDF-MLP (Yu et al., NeurIPS 2022; code: autonomousvision/monosdf, code/confs/scannet_mlp.conf and
# code/model/loss.py): SDF MLP 8x256 (skip at 4, 6 frequencies, inside-out geometric init), colour MLP 2x256,
# VolSDF density beta 0.1; losses: colour L1 mean (nn.L1Loss), eikonal 0.05, smoothness 0.005, depth 0.1,
# normal L1 0.05 + cosine 0.05 (our normal loss is L1 + (1 - cos) with one weight: 0.05); each batch from one
# image (its depth alignment is per image).
# Departures: NeuS up-sampling for the error-bounded sampler; eikonal on the ray samples (MonoSDF: random + near-
# surface points); no per-image appearance code; no gradient-matching depth term (MonoSDF adds 0.5 x one over its
# 32 x 32 arrangement of randomly drawn rays, which are not image neighbours). Kept from our schedule: steps, rays
# (MonoSDF: 1024; `schedule.rays_per_batch=1024` matches it), samples, lr (MonoSDF: 5e-4), warm-up, widths.
defaults:
  - override /geometry: mlp
  - override /sampler: random
  - override /nc: "off"
  - override /density: volsdf
  - override /depth: "on"
  - override /prior_filter: none
sampler:
  images_per_batch: 1
system:
  lambda_n: 0.05
  lambda_e: 0.05
  lambda_smooth: 0.005
  # depth weight 0.1: set by depth=on (conf/depth/on.yaml), so `depth=off` on the command line turns it off
  color_reduction: mean
  color:
    num_layers: 2
