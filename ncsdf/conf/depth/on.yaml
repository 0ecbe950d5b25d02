# @package _global_
# MonoSDF's monocular depth loss: per image of the batch, the rendered z-depth aligned to the prior depth by a
# least-squares scale and shift, then MSE (MonoSDF code/model/loss.py, data term; weight 0.1 in
# code/confs/scannet_*.conf). The dataset must provide depth priors (e.g. NNNNNN_depth.npy, MonoSDF format).
system:
  lambda_d: 0.1
  depth_min_rays: 8       # an image needs this many rays crossing the surface in the batch to be aligned
dataset:
  load_depth: true
