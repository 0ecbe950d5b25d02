# @package _global_
# The six rows of the paper's ablation table (Table 3) as one multirun:
#   python launch.py -m +experiment=ablation [dataset=... schedule=...]
#   python launch.py -m +experiment=ablation dataset=synthetic/room_unbiased +row=hybrid_ips,ours
# Each job is one `row` option; the sweep writes summary.csv / summary.md in its directory.
hydra:
  sweeper:
    params:
      +row: mlp_baseline,grid_baseline,hybrid,mlp_ips,hybrid_ips,ours
trainer:
  enable_progress_bar: false
