# @package _global_
# Ablation row (paper Table 3): geometry=mlp sampler=random nc=off
defaults:
  - override /geometry: mlp
  - override /sampler: random
  - override /nc: "off"
