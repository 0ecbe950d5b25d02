# VolSDF's density (Yariv et al. 2021, eq. 2): sigma = (1/beta) Psi_beta(-s), learnable beta, opacity 1 - exp(-sigma delta).
# Values of VolSDF's and MonoSDF's code (MonoSDF code/confs/scannet_mlp.conf: density.params_init.beta = 0.1,
# beta_min = 0.0001). Samples: NeuS up-sampling stands in for VolSDF's error-bounded sampler (docs/method.md).
_target_: ncsdf.models.density.LaplaceDensity
init_beta: 0.1
beta_min: 1.0e-4
