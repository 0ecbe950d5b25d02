# @package _global_
# Ablation row (paper Table 3): geometry=grid sampler=random nc=off
defaults:
  - override /geometry: grid
  - override /sampler: random
  - override /nc: "off"
