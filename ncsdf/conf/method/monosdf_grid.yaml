# @package _global_
# MonoSDF-Grid (Yu et al., NeurIPS 2022; code: autonomousvision/monosdf, code/confs/scannet_grids.conf and
# code/model/network.py ImplicitNetworkGrid): a hash grid of 16 levels x 2 features, resolution 16 to 2048,
# 2^19 entries per level, decoded by a 2x256 MLP; grid lr x20; colour MLP 2x256; VolSDF density beta 0.1;
# the losses of monosdf_mlp (colour L1 mean, eikonal 0.05, smoothness 0.005, depth 0.1, normal 0.05); one image
# per batch. Departures as monosdf_mlp, and MonoSDF's decoder also sees a 6-frequency positional encoding (ours:
# the grid features alone). Kept from our schedule: steps, rays, samples, lr, warm-up.
defaults:
  - override /geometry: grid
  - override /sampler: random
  - override /nc: "off"
  - override /density: volsdf
  - override /depth: "on"
  - override /prior_filter: none
geometry:
  num_levels: 16
  features_per_level: 2
  min_resolution: 16
  max_resolution: 2048
  log2_hashmap_size: 19
  hidden_dim: 256
  decoder_layers: 2
  grid_lr_factor: 20.0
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
