# ScanNet scene0084_00 as preprocessed by MonoSDF (${data_root}/scannet/scan2, 384x384, OmniData normals).
# Protocol: evaluate with eval=monosdf (GT: scannet/GTmesh_lowres/0084_00.obj; cameras: scan2/pose, scan2/intrinsic).
_target_: ncsdf.data.scannet.ScanNetDataModule
data_root: ${oc.env:NCSDF_DATA,data}
scene_id: scene0084_00
load_depth: false
require_eval_assets: true
eval_protocol: monosdf
val_views: 2
