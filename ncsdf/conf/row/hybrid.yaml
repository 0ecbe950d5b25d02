# @package _global_
# Ablation row (paper Table 3): geometry=hybrid sampler=random nc=off
defaults:
  - override /geometry: hybrid
  - override /sampler: random
  - override /nc: "off"
