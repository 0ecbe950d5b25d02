# @package _global_
# Informative pixel sampling (paper 3.3). Global package so that it can add its preview callback.
sampler:
  _target_: ncsdf.data.informative.InformativePixelSampler
  _partial_: true
  seed: ${seed}
  # Coarse to fine, knots at fractions of the run, linear in between (paper gives no values: our choice).
  milestones: [0.0, 0.25, 0.75]
  ratio: [0.0, 0.0, 0.3]       # r: share of a batch drawn from {texture >= l_i}; starts at 0 (pure random)
  threshold: [0.2, 0.2, 0.4]   # l_i on texture intensity in [0, 1]
  canny_low: 50.0              # cv2.Canny thresholds on the 8-bit grey image; our choice
  canny_high: 150.0
  blur_sigma: 2.0              # texture intensity = Gaussian-blurred edge map / scene max; our choice
  cache_dir: ~/.cache/ncsdf/texture
callbacks:
  texture_preview:
    _target_: ncsdf.callbacks.texture_preview.TexturePreview
    max_images: 4
