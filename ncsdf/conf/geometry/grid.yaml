# Grid geometry (paper 3.4, "Grid(baseline)"): multi-resolution voxel grids + shallow SDF decoder.
_target_: ncsdf.models.grid.GridGeometry
num_levels: 8              # paper 4.1: 8-layer voxel grids
features_per_level: 4      # paper 4.1: 4 channels per layer
min_resolution: 16         # per scene (paper: "adjusted to the scene's complexity"); our choice for a room
max_resolution: 128        # per scene; our choice for a room (3.9 cm cells in a 5 m room); raise for detail
log2_hashmap_size: 17      # our choice (measured): levels with more corners than 2^17 are hashed; ~2.9M grid params
feature_dim: 64            # F_g width; our choice
hidden_dim: 128            # decoder width; our choice: narrower decoders give a visibly lumpy initial sphere
decoder_layers: 2          # our choice; the paper's 4-hidden-layer decoder is the hybrid's fusion decoder
radius: 0.8                # inside-out sphere init, as the MLP geometry
inside_out: true
softplus_beta: 100.0
weight_norm: false
gradient: analytic         # analytic (double backward) | numerical (Neuralangelo FD); analytic measured faster
fd_anneal_fraction: 1.0   # numerical only: FD step from coarsest to finest cell size over this fraction of the run
grid_lr_factor: 10.0       # grid lr = 10 x base lr; our choice (MonoSDF-grid uses 20x)
