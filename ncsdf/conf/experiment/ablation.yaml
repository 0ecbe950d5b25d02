# @package _global_
# The six rows of the paper's ablation table (Table 3), plus Ours with the paper's exact stage 2, as one multirun:
#   python launch.py -m +experiment=ablation [dataset=... schedule=...] [seed=0,1,2]
#   python launch.py -m +experiment=ablation dataset=synthetic/room_unbiased +row=hybrid_ips,ours
# Each job is one `row` option (x seed); the sweep writes summary.md / summary.csv (per method: mean ± std
# over seeds, paired effects with 95% intervals) and jobs.csv in its directory.
hydra:
  sweeper:
    params:
      +row: mlp_baseline,grid_baseline,hybrid,mlp_ips,hybrid_ips,ours,ours_paper
trainer:
  enable_progress_bar: false
