# NeuS's logistic density (NeuS eq. 13): learnable sharpness tau (inv_s), the paper's renderer (section 3.1).
_target_: ncsdf.models.density.NeuSDensity
init_inv_s: 20.0       # NeuS init (exp(10 * 0.3))
min_inv_s: 1.0
final_min_inv_s: ${schedule.final_min_inv_s}   # floor rises to this (null: learned tau only, NeuS)
floor_fraction: 1.0    # ... over this fraction of the run
