# @package _global_
# The exact path: fp32 hidden layers, nn.Softplus, F.linear for bf16 products (linear_kernel=native), one product for the output layer's rows, the per-parameter Adam loop, autograd's grid interpolation, and
# the NeuS up-sampling from the network (the paper's computation; the fast paths' departures: docs/method.md).
defaults:
  - override /upsampling: network
hidden_precision: fp32
softplus: native
linear_kernel: native
sdf_head: joint
feature_precision: fp32
grid_interpolation: autograd
float32_matmul_precision: highest
system:
  fused_adam: false
