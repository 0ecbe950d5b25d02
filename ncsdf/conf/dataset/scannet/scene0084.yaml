# ScanNet scene0084_00 as preprocessed by MonoSDF (${data_root}/scannet/scan2, 384x384, OmniData normals).
# Protocol: eval=monosdf (selected below) (GT: scannet/GTmesh_lowres/0084_00.obj; cameras: scan2/pose, scan2/intrinsic).
defaults:
  - override /eval@_global_.eval: monosdf   # the ScanNet protocol of MonoSDF / ManhattanSDF
  - _self_
_target_: ncsdf.data.modules.scannet.ScanNetDataModule
data_root: ${oc.env:NCSDF_DATA,data}
scene_id: scene0084_00
require_eval_assets: true
val_views: 2
