# @package _global_
# Texture-gated compensation (the default of nc=on), stated explicitly.
system:
  texture_gate: 0.2
