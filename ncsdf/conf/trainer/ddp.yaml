# Distributed data parallel: `trainer=ddp trainer.devices=N` trains with N processes, one per GPU
# (on a CPU-only machine, N CPU processes over the gloo backend). `python launch.py` stays the command:
# Lightning re-launches it for ranks 1..N-1 into rank 0's run directory (ncsdf/distributed.py).
# Per rank: dataset.rays_per_batch rays from the rank's own pixel stream (rank 0: the seed's own stream),
# so one step sees N x rays_per_batch rays; gradients are averaged over the ranks. Rank zero alone writes
# files (config, validation images, checkpoints, logs, mesh, metrics) and evaluates.
defaults:
  - default
devices: auto            # GPUs: all visible; CPU: 1 unless given (trainer.devices=2)
strategy:
  _target_: ncsdf.distributed.DDPStrategy
  find_unused_parameters: true   # f_n idles in stage 1 and on a rank whose batch has no textured ray
use_distributed_sampler: false   # every rank steps through the same step indices and renders every
                                 # validation view (rank zero saves them), as a single process does
