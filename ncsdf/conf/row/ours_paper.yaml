# @package _global_
# Ablation row: Ours with the paper's exact stage 2 (compensation on every ray, no texture gate):
# geometry=hybrid sampler=ips nc=on system.texture_gate=null
defaults:
  - override /geometry: hybrid
  - override /sampler: ips
  - override /nc: "on"
system:
  texture_gate: null
