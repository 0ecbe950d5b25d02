# @package _global_
# NeuS (Wang et al., NeurIPS 2021; code: Totoro97/NeuS, confs/womask.conf): SDF MLP 8x256 with a skip at layer 4,
# 6 position frequencies, colour MLP 4 layers with 4 view frequencies, logistic density with inv_s = exp(10 * 0.3),
# eikonal 0.1, no priors; colour L1 summed over channels per ray (its `reduction='sum' / mask_sum`).
# Kept from our schedule (`schedule=`): steps, rays per batch, samples per ray, lr, warm-up, the tau floor, widths
# (`size=`); NeuS's own: 300k steps, 512 rays, 64 + 64 samples, lr 5e-4, and a NeRF++ background (none here: the
# rays of an indoor scene end inside the room's box).
defaults:
  - override /geometry: mlp
  - override /sampler: random
  - override /nc: "off"
  - override /density: neus
  - override /depth: "off"
  - override /prior_filter: none
system:
  lambda_n: 0.0
  lambda_e: 0.1
  color_reduction: ray_sum
