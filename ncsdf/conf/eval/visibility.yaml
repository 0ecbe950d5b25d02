# Exact-GT scenes (synthetic, ICL-NUIM): keep points of each mesh seen unoccluded by some training
# camera (a depth test against that mesh's own rendered depth), then compare surface samples.
_target_: ncsdf.eval.score.Evaluate
settings:
  _target_: ncsdf.eval.protocols.EvalSettings
  protocol: visibility
  threshold: 0.05
  points: surface
  num_surface_points: 200000
  seed: 0
  near: 0.05
  depth_tolerance: 0.02
  visibility_cull_backfaces: false
write_pictures: true
device: auto
