# @package _global_
# The paper-scale widths: each geometry option's own hidden_dim (MLP 8x256, hybrid 256), colour 256, f_n 256.
size:
  compensation_hidden_dim: 256  # f_n width (nc=on)
