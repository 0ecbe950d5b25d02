# @package _global_
# NeuRIS (Wang et al., ECCV 2022; code: jiepengwang/NeuRIS, confs/neuris.conf and models/loss.py): NeuS with an
# SDF MLP 8x256 (skip at 4, 6 frequencies, inside-out init), colour MLP 4x256, eikonal 0.1, colour L1 summed per
# ray, a normal prior with the angular error (weight 1.0) on the pixels its patch check keeps (prior_filter=neuris).
# Departures: NeuRIS ramps the normal weight up over its first 2e4 steps and also drops pixels whose rendered
# normal is > 30 degrees from the prior (not here); kept from our schedule: steps, rays, samples, lr (NeuRIS 2e-4),
# warm-up, widths.
defaults:
  - override /geometry: mlp
  - override /sampler: random
  - override /nc: "off"
  - override /density: neus
  - override /depth: "off"
  - override /prior_filter: neuris
system:
  lambda_n: 1.0
  lambda_e: 0.1
  normal_error: angle
  color_reduction: ray_sum
