# @package _global_
# Ungated stage 2 with f_n(v) only.
system:
  texture_gate: null
  compensation:
    inputs: [view]
