# @package _global_
# No normal compensation: the prior supervises the rendered SDF normal (NeuSSystem).
system:
  _target_: ncsdf.systems.neus.NeuSSystem
