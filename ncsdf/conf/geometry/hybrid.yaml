# Hybrid geometry (paper 3.4): MLP branch F_smooth + grid branch F_grid, fused by a shallow decoder.
_target_: ncsdf.models.hybrid.HybridGeometry
num_layers: 4              # paper 4.1: the smooth branch is an MLP with 4 hidden layers
hidden_dim: 256            # our choice
smooth_dim: 64             # width of F_smooth; our choice
num_frequencies: 6         # positional encoding of the MLP branch, as conf/geometry/mlp.yaml
radius: 0.8                # inside-out sphere init of the MLP branch (the hybrid's initial SDF)
inside_out: true
weight_norm: true
softplus_beta: 100.0
num_levels: 8              # paper 4.1
features_per_level: 4      # paper 4.1
min_resolution: 16         # per scene; our choice for a room
max_resolution: 128        # per scene; our choice for a room (3.9 cm cells in a 5 m room); raise for detail
log2_hashmap_size: 17      # our choice (measured), see conf/geometry/grid.yaml
decoder_hidden_dim: 64     # our choice
decoder_layers: 4          # paper 4.1: the geometry decoder has 4 hidden layers
feature_dim: 64            # F_g width; our choice
grid_lr_factor: 10.0       # grid lr = 10 x base lr; our choice
