# @package _global_
# The paper's Table 1 methods as one multirun, on the same data, schedule and evaluation:
#   python launch.py -m +experiment=baselines [dataset=... schedule=...] [seed=0,1,2]
# Each job is one `method` preset (conf/method/) x seed; the sweep writes summary.md / summary.csv (per method:
# mean ± std over seeds) and jobs.csv in its directory.
hydra:
  sweeper:
    params:
      method: neus,volsdf,monosdf_mlp,monosdf_grid,neuris,ncsdf
trainer:
  enable_progress_bar: false
