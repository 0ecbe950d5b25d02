# ScanNet protocol of MonoSDF / ManhattanSDF: render the mesh's depth at every 10th frame (968x1296,
# near 0.05 m, front faces only), re-fuse into a TSDF (1 cm voxels, 3 cm truncation, 5 m cut-off),
# then compare 2 cm down-sampled vertices with the GT mesh's.
_target_: ncsdf.eval.score.Evaluate
settings:
  _target_: ncsdf.eval.protocols.EvalSettings
  protocol: monosdf
  threshold: 0.05
  points: vertices
  voxel_size: 0.02
  near: 0.05
  frame_stride: 10
  width: 1296
  height: 968
  tsdf_voxel: 0.01
  tsdf_trunc: 0.03
  depth_trunc: 5.0
  cull_backfaces: true
  half_pixel_shift: true   # as MonoSDF's script (pyrender samples pixel centres at +0.5, Open3D fuses at +0); false: consistent pixel centres
write_pictures: true
device: auto
