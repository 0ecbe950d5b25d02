# @package _global_
# Control: f_n fixed at the identity (max angle 0), the paper's ungated stage 2: only the code path
# and the random stream differ from Hybrid+IPS.
system:
  texture_gate: null
  compensation:
    max_angle_deg: 0.0
