# @package _global_
# The paper's stage 2: f_n(x, v, n_sdf, F_g) on every ray, no texture gate.
system:
  texture_gate: null
