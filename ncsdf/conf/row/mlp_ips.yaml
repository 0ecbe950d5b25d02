# @package _global_
# Ablation row (paper Table 3): geometry=mlp sampler=ips nc=off
defaults:
  - override /geometry: mlp
  - override /sampler: ips
  - override /nc: "off"
