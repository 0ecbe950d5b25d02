# @package _global_
# Why the paper's stage 2 costs F-score here: variants of the Ours row (hybrid + IPS + nc=on) under
# unbiased and biased priors, one run each (conf/nc_variant/*):
#   python launch.py -m +experiment=nc_investigation [+nc_variant=identity,gate] [dataset=synthetic/room]
# then: ncsdf-analyze regions multirun/<date>/<time>/*   (walls / floor / objects)
defaults:
  - /row: ours
hydra:
  sweeper:
    params:
      dataset: synthetic/room_unbiased,synthetic/room
      +nc_variant: identity,paper,view_normal,view,slow_lr,gate
trainer:
  enable_progress_bar: false
