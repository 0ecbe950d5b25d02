# @package _global_
# The plain computation in one override: fp32 hidden layers, nn.Softplus, Adam's per-parameter loop, and the NeuS
# up-sampling from the network (the paper's computation; the fast paths: docs/performance.md).
defaults:
  - override /upsampling: network
hidden_precision: fp32
compute:
  _target_: ncsdf.compute.ComputePolicy.build
  mode: exact
  hidden_precision: ${hidden_precision}
  accelerator: ${trainer.accelerator}
