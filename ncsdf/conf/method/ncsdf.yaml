# @package _global_
# NC-SDF (Chen et al., CVPR 2024): hybrid geometry, informative pixel sampling, normal compensation; NeuS density,
# no depth prior. The default; a `+row=` (conf/row/) or a group override (geometry=, sampler=, nc=) changes it.
defaults:
  - override /geometry: hybrid
  - override /sampler: ips
  - override /nc: "on"
  - override /density: neus
  - override /depth: "off"
  - override /prior_filter: none
