# Local parallel jobs (hydra-joblib-launcher; `pip install -e '.[launchers]'`):
#   python launch.py -m hydra/launcher=parallel +experiment=ablation seed=0,1,2 [hydra.launcher.n_jobs=2]
# Each job sets its torch threads to cores / n_jobs (`machine.threads: auto`, ncsdf/conf/machine/default.yaml), so jobs do not
# oversubscribe the CPU. On a 2-core machine 2 jobs x 1 thread beat sequential 2-thread jobs by 12%
# (docs/results.md: launchers); results differ in the last digits between thread counts.
defaults:
  - joblib
n_jobs: 2
