# @package _global_
# The quick schedule up to commit b4d010b: 1200 steps, 16 + 16 samples per ray, two validation passes. The
# ablation, baseline and investigation tables of docs/results.md were measured with it, in exact fp32:
# add `compute=exact` (fp32, nn.Softplus, Adam's loop, autograd's grids, the up-sampling from the network) to rerun them as measured.
# Its up-sampling reads the 16 coarse samples (up_sample_probes: 0), as the quick schedule did up to commit 0b91eaa.
defaults:
  - quick
  - _self_
schedule:
  stage2_start: 300
  max_steps: 1200
  warmup_steps: 100
  n_samples: 16
  n_importance: 16
  up_sample_probes: 0
  val_every: 600
  checkpoint_every: 600
