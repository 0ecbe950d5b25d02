# @package _global_
# Ablation row (paper Table 3): geometry=hybrid sampler=ips nc=off
defaults:
  - override /geometry: hybrid
  - override /sampler: ips
  - override /nc: "off"
