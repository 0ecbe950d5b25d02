# @package _global_
# Normal compensation (paper 3.2): NCSDFSystem, which switches itself to stage 2 at schedule.stage2_start.
system:
  _target_: ncsdf.systems.ncsdf.NCSDFSystem
  stage2_start: ${schedule.stage2_start}   # first step of stage 2 (two-stage training)
  compensation:
    _target_: ncsdf.models.compensation.NormalCompensation
    feature_dim: ${geometry.feature_dim}
    hidden_dim: ${size.compensation_hidden_dim}   # width: our choice (conf/size)
    num_layers: 4          # paper 4.1: f_n is an MLP with 4 hidden layers
    position_frequencies: 6
    view_frequencies: 4
    max_angle_deg: 45.0    # tanh-bounded angles; our choice
    inputs: [position, view, normal, feature]   # paper eq. 5: f_n(x, v, n_sdf, F_g)
    detach_inputs: true    # f_n's gradients do not reach the geometry except through the rotated normal; our choice
  compensation_lr: ${schedule.lr}
  texture_gate: 0.2        # compensate only on textured pixels (needs sampler=ips); our addition, null = the paper
