# SLURM cluster jobs (hydra-submitit-launcher; `pip install -e '.[launchers]'`), one GPU per job:
#   python launch.py -m hydra/launcher=slurm hydra.launcher.partition=gpu +experiment=ablation seed=0,1,2 schedule=paper
# Set partition/account/qos for your cluster; every submitit option can be overridden the same way
# (hydra.launcher.timeout_min=..., hydra.launcher.mem_gb=...). Logs go to <sweep dir>/.submitit/.
# Pre-empted or timed-out jobs are requeued: add ckpt_path=auto and each requeued job resumes its own run directory
# from the checkpoint written when the signal came (docs/training.md, "Clusters").
defaults:
  - submitit_slurm
timeout_min: 120          # the paper schedule (100k steps) plus mesh and evaluation on one GPU
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32
partition: null
max_num_timeout: 3        # requeue a job that reaches timeout_min up to 3 times (pre-empted jobs are requeued anyway)
