# @package _global_
# Ungated stage 2 with f_n(v, n_sdf) only.
system:
  texture_gate: null
  compensation:
    inputs: [view, normal]
