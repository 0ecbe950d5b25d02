# @package _global_
# Ungated stage 2 with f_n at a tenth of the learning rate.
system:
  texture_gate: null
  compensation_lr: 1.0e-4
