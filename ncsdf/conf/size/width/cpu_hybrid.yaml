# @package _global_
# size=cpu with geometry=hybrid: the MLP branch 4 x 96 (size=cpu's 128 otherwise). Over seeds 0-4 the default run
# scored within noise of 128 (+0.2 F points), each step taking 0.88x as long (docs/results.md, "A narrower MLP branch");
# geometry.hidden_dim=128 returns to the earlier width.
geometry:
  hidden_dim: 96
