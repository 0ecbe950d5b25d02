# Top-level config. Every option of a group below is a working choice (the groups: README.md, "Configuration").
defaults:
  - _self_               # the values below are the base; the groups override them
  - eval: visibility     # a dataset config may override this (ScanNet selects monosdf)
  - dataset: synthetic/room   # the bundled synthetic room; analytic/tiny for smoke tests
  - geometry: hybrid          # the paper's full method by default: hybrid + ips + nc=on
  - sampler: ips
  - upsampling: cached      # cached: the NeuS up-sampling reads a 40^3 SDF grid refreshed every 20 steps | network (NeuS)
  - nc: "on"
  - density: neus           # neus | volsdf: how SDF values become opacities
  - depth: "off"            # on: MonoSDF's monocular depth loss
  - prior_filter: none      # none | neuris: NeuRIS's image-consistency check of the normal prior
  - method: ncsdf           # a paper's whole setting (conf/method/): ncsdf | neus | volsdf | monosdf_mlp | monosdf_grid | neuris
  - size: cpu               # how big: network widths (after geometry and nc, which it narrows)
  - optional size/width@_global_: ${size}_${geometry}   # a size's width for one geometry where it differs (size/width/)
  - schedule: quick          # how long: steps, rays, samples (schedule=paper selects size=paper)
  - logger: csv
  - trainer: default        # Lightning Trainer arguments; trainer=ddp trainer.devices=N: N processes (conf/trainer/ddp.yaml)
  - compute: fast           # how the numbers are computed (ncsdf/compute.py): fast | exact (the plain computation, upsampling=network)
  - machine: default        # process settings: threads, subnormal flushing, malloc (change no value)

seed: 0
hidden_precision: auto   # auto: bf16 on GPUs with native bf16, fp32 on CPUs (bf16 cost the default run 2.3 F points over 5 seeds on a CPU: docs/performance.md) | fp32 | bf16: every MLP's hidden layers under bf16 autocast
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
  density: ${density}
  n_samples: ${schedule.n_samples}
  n_importance: ${schedule.n_importance}
  up_sample_steps: ${schedule.up_sample_steps}
  up_sample_probes: ${schedule.up_sample_probes}
  upsampling_cache: ${upsampling}   # the upsampling group: null (the network) or an UpsamplingSDFCache
  compute: ${compute}
  lambda_n: 0.1            # paper 4.1
  lambda_e: 0.1            # paper 4.1
  normal_error: l1_cos     # L1 + (1 - cos) (paper eq. 14, MonoSDF); angle: the angle in radians (NeuRIS)
  color_reduction: ray_sum # per-ray L1 norm (NC-SDF eq. 13, NeuS): +3.6 F points over mean on 3 seeds (docs/method.md); mean: over rays and channels (MonoSDF)
  lambda_smooth: 0.0       # MonoSDF's smoothness of SDF normals between nearby points (its presets: 0.005)
  smooth_offset: 0.01      # neighbour offset U(-0.005, 0.005)^3 (MonoSDF)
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
    evaluate: ${oc.select:eval,null}   # the eval group scores the final mesh; ~eval skips it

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
