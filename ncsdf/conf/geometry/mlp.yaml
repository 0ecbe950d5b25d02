# MLP geometry (NeuS / MonoSDF): positional encoding + 8x256 Softplus MLP, skip at layer 4.
_target_: ncsdf.models.geometry.MLPGeometry
num_layers: 8
hidden_dim: 256
feature_dim: 256
num_frequencies: 6
skip_layers: [4]
radius: 0.6          # inside-out sphere init: SDF = radius - |x| (positive around the cameras)
inside_out: true
weight_norm: true
softplus_beta: 100.0
