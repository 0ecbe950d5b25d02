# Top-level config. Every option of a group below is a working choice; see README "Config groups".
defaults:
  - _self_               # the values below are the base; the groups override them
  - eval: visibility     # a dataset config may override this (ScanNet selects monosdf)
  - dataset: synthetic/room   # the bundled synthetic room; analytic/tiny for smoke tests
  - geometry: hybrid          # the paper's full method by default: hybrid + ips + nc=on
  - sampler: ips
  - nc: "on"
  - size: cpu               # how big: network widths (after geometry and nc, which it narrows)
  - schedule: quick          # how long: steps, rays, samples (schedule=paper selects size=paper)
  - logger: csv

seed: 0
hidden_precision: fp32   # fp32 (exact) | bf16: hidden layers of every MLP under bf16 autocast (AMX CPUs, GPUs)
threads: auto            # torch threads per job: auto = cores / n_jobs under hydra/launcher=parallel, else all cores
flush_denormals: true   # CPU: subnormal floats as zero (a trained model steps 1.2-1.4x faster); see ncsdf/utils/numerics.py
ckpt_path: null          # resume from a checkpoint (e.g. <run>/checkpoints/last.ckpt)
output_root: outputs
run_dir: ${output_root}/manual   # used only outside a Hydra app (tests, notebooks)

dataset:                 # every dataset option adds its own keys to these
  sampler: ${sampler}
  rays_per_batch: ${schedule.rays_per_batch}

system:
  geometry: ${geometry}
  color:
    _target_: ncsdf.models.color.ColorNet
    feature_dim: ${geometry.feature_dim}
    hidden_dim: 256        # size=cpu narrows it
    num_layers: 4          # paper 4.1: colour MLP with 4 hidden layers
    view_frequencies: 4
    hidden_precision: ${hidden_precision}
  variance:
    _target_: ncsdf.models.variance.Variance
    init_inv_s: 20.0       # NeuS init (exp(10 * 0.3))
    min_inv_s: 1.0
    final_min_inv_s: ${schedule.final_min_inv_s}   # floor rises to this (null: learned tau only, NeuS)
    floor_fraction: 1.0    # ... over this fraction of the run
  n_samples: ${schedule.n_samples}
  n_importance: ${schedule.n_importance}
  up_sample_steps: ${schedule.up_sample_steps}
  lambda_n: 0.1            # paper 4.1
  lambda_e: 0.1            # paper 4.1
  color_reduction: mean    # L1 mean over rays and channels (MonoSDF's code); ray_sum: per-ray L1 norm (NC-SDF eq. 13, NeuS)
  lr: ${schedule.lr}
  warmup_steps: ${schedule.warmup_steps}
  lr_final_ratio: ${schedule.lr_final_ratio}
  cos_anneal_steps: ${schedule.cos_anneal_steps}
  val_chunk: ${schedule.val_chunk}

callbacks:
  mesh_export:
    _target_: ncsdf.callbacks.mesh_export.MeshExport
    resolution: ${schedule.mesh_resolution}
    every_n_steps: 0       # >0: also write meshes/step_XXXXXX.ply every k steps
    sparse: true           # SDF evaluated only near the surface: the dense mesh, 2.5x (160^3) to 11x (512^3) faster; false: dense
    evaluate: ${oc.select:eval,null}   # the eval group scores the final mesh; ~eval skips it

trainer:
  accelerator: auto
  devices: 1
  precision: 32-true
  log_every_n_steps: 10
  enable_progress_bar: true

hydra:
  run:
    dir: ${output_root}/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
  callbacks:
    sweep_summary:
      _target_: ncsdf.sweep.SweepSummary
