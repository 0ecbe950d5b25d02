# Top-level config. Every option of a group below is a working choice; see README "Config groups".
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
  - optional size_geometry: ${size}_${geometry}   # a size's width for one geometry where it differs (conf/size_geometry/SIZE_GEOMETRY.yaml)
  - schedule: quick          # how long: steps, rays, samples (schedule=paper selects size=paper)
  - logger: csv
  - trainer: default        # Lightning Trainer arguments; trainer=ddp trainer.devices=N: N processes (conf/trainer/ddp.yaml)
  - compute: fast           # fast: the settings below and upsampling=cached | exact: the plain computation in one override

seed: 0
hidden_precision: auto   # auto: bf16 on GPUs with native bf16, fp32 on CPUs (bf16 cost the default run 2.3 F points over 5 seeds on an AVX512-BF16 CPU: docs/results.md, "A CPU with AVX512-BF16") | fp32 (exact) | bf16: hidden layers of every MLP under bf16 autocast
softplus: auto           # auto: fused with bf16 layers where torch.compile builds kernels, else native | native (nn.Softplus, exact) | fused: own first/second derivatives, kernels fused by torch.compile (ncsdf/models/softplus.py)
linear_kernel: onednn    # onednn: the bf16 layers' products on CPU with the bias added inside oneDNN's kernel, the same bits as native, a 65536 x 256 layer's forward 0.87x and the bf16 equal-work step 0.97-0.98x on a Zen 4 CPU (docs/results.md, "The bias inside oneDNN's product") | native: F.linear under autocast (ncsdf/models/linear.py)
grid_interpolation: autograd  # autograd (the plain expression) | fused: the grids' trilinear interpolation with its own derivatives in compiled kernels, the same values to float rounding; on a 2-core AMD EPYC ~5% off the default run's training, F within noise on average but 0.569 on seed 1 (docs/results.md, "Fused grid interpolation")
sdf_head: separate       # separate: the SDF row of the MLP and grid geometries' output layer as its own product (the eikonal gradient skips the feature rows, up-sampling and mesh export compute no features), the same values to float rounding | joint: one product of all rows (ncsdf/models/mlp.py SDFMLP)
feature_precision: hidden  # hidden: with sdf_head=separate the MLP and grid geometries' feature rows as a product at the hidden layers' precision (bf16 under bf16, which the colour net's input rounds them to anyway; fp32 on CPUs under auto): the bf16 equal-work step 0.96x, F within noise (docs/results.md, "Feature rows at the hidden precision") | fp32: an fp32 product, as the SDF row
threads: auto            # torch threads per job: auto = cores / n_jobs under hydra/launcher=parallel, else all cores
float32_matmul_precision: highest  # highest: exact fp32 matmuls | high: TF32 on NVIDIA GPUs from Ampere (the fp32 input / output layers and the exact path; unmeasured here, benchmarks/gpu_check.sh times it) | medium: bf16; see ncsdf/utils/numerics.py
flush_denormals: true   # CPU: subnormal floats as zero (a trained model steps 1.2-1.4x faster); see ncsdf/utils/numerics.py
keep_freed_memory: true # CPU (glibc): malloc keeps freed memory for reuse, no page faults on large tensors (the paper-size fp32 step ~2x faster, values bit-identical); see ncsdf/utils/memory.py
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
    linear_kernel: ${linear_kernel}
  density: ${density}
  n_samples: ${schedule.n_samples}
  n_importance: ${schedule.n_importance}
  up_sample_steps: ${schedule.up_sample_steps}
  up_sample_probes: ${schedule.up_sample_probes}
  upsampling_cache: ${upsampling}   # the upsampling group: null (the network) or an UpsamplingSDFCache
  lambda_n: 0.1            # paper 4.1
  lambda_e: 0.1            # paper 4.1
  normal_error: l1_cos     # L1 + (1 - cos) (paper eq. 14, MonoSDF); angle: the angle in radians (NeuRIS)
  color_reduction: ray_sum # per-ray L1 norm (NC-SDF eq. 13, NeuS): +3.6 F points over mean on 3 seeds (docs/results.md); mean: over rays and channels (MonoSDF)
  lambda_smooth: 0.0       # MonoSDF's smoothness of SDF normals between nearby points (its presets: 0.005)
  smooth_offset: 0.01      # neighbour offset U(-0.005, 0.005)^3 (MonoSDF)
  lr: ${schedule.lr}
  warmup_steps: ${schedule.warmup_steps}
  lr_final_ratio: ${schedule.lr_final_ratio}
  cos_anneal_steps: ${schedule.cos_anneal_steps}
  val_chunk: ${schedule.val_chunk}
  fused_adam: true         # torch's fused Adam kernel, the same update up to float rounding (tests/test_optimizer.py); false: the per-parameter loop
  backward_to_parameters: true   # backward only into the parameters, pruning the sample points' gradients: bit-identical, ~10% faster; false: plain loss.backward()

callbacks:
  mesh_export:
    _target_: ncsdf.callbacks.mesh_export.MeshExport
    resolution: ${schedule.mesh_resolution}
    every_n_steps: 0       # >0: also write meshes/step_XXXXXX.ply every k steps
    sparse: true           # SDF evaluated only near the surface: the dense mesh, 2.5x (160^3) to 11x (512^3) faster; false: dense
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
