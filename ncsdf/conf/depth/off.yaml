# @package _global_
# No depth prior (NeuS, VolSDF, NeuRIS, NC-SDF); the dataset's depth files are neither read nor checked.
system:
  lambda_d: 0.0
dataset:
  load_depth: false
