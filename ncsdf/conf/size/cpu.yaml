# @package _global_
# CPU network widths (our choice: the paper gives layer counts, not widths); the default, with schedule=quick.
size:
  compensation_hidden_dim: 64   # f_n width (nc=on)
geometry:
  hidden_dim: 128             # the MLP geometry 8 x 128, the grid's decoder; the hybrid's MLP branch 96 (size/width/cpu_hybrid.yaml)
system:
  color:
    hidden_dim: 64
