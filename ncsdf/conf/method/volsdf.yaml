# @package _global_
# VolSDF (Yariv et al., NeurIPS 2021; code: lioryariv/volsdf, confs/dtu.conf): SDF MLP 8x256 with a skip at
# layer 4 and 6 frequencies, Laplace density with beta 0.1 (min 1e-4), eikonal 0.1, colour L1 mean over rays and
# channels (nn.L1Loss), no priors. Departure: NeuS up-sampling stands in for VolSDF's error-bounded sampler.
# Kept from our schedule: steps, rays, samples, lr, warm-up, widths (VolSDF: 200k steps, 1024 rays, lr 5e-4).
defaults:
  - override /geometry: mlp
  - override /sampler: random
  - override /nc: "off"
  - override /density: volsdf
  - override /depth: "off"
  - override /prior_filter: none
system:
  lambda_n: 0.0
  lambda_e: 0.1
  color_reduction: mean
