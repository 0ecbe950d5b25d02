# Compare the exported mesh with the GT mesh as given (no culling); Atlas-style vertex point sets.
_target_: ncsdf.eval.score.Evaluate
settings:
  _target_: ncsdf.eval.protocols.EvalSettings
  protocol: none
  threshold: 0.05
  points: vertices
  voxel_size: 0.02
  num_surface_points: 200000
  seed: 0
write_pictures: true
device: auto
