# @package _global_
# The normal prior on every pixel (NC-SDF, MonoSDF).
system:
  prior_filter: null
