# @package _global_
# Smoke-test widths (schedule=smoke selects them).
size:
  compensation_hidden_dim: 32   # f_n width (nc=on)
geometry:
  hidden_dim: 64
system:
  color:
    hidden_dim: 32
