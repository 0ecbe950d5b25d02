# The synthetic room with blur + noise priors only (no view-dependent bias).
defaults:
  - /dataset/synthetic/room@_here_
  - _self_
params:
  bias_mode: none
