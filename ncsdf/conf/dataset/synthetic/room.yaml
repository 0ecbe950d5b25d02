# Bundled synthetic room (5 x 4 x 2.7 m), quick CPU size; generated once into the cache (~30 s).
# Any generator parameter can be overridden, e.g. dataset.params.noise_sigma=0.1 dataset.params.seed=3
_target_: ncsdf.data.modules.synthetic.SyntheticDataModule
cache_dir: ${oc.env:NCSDF_CACHE,'~/.cache/ncsdf'}/synthetic
val_views: 1   # one view (the first): each 160x120 view costs 8-10 s of the default run's validation on 2 CPU cores; 2 for the first and last
params:
  seed: 0
  width: 160
  height: 120
  n_views: 48
  bias_mode: view          # view-dependent prior bias (the default, as real monocular priors)
  normal_blur_sigma: 0.012
  bias_deg: 22.0
  bias_exponent: 1.5
  rotation_field_deg: 6.0
  noise_sigma: 0.08
