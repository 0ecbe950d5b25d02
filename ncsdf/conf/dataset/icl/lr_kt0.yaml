# ICL-NUIM living room, trajectory lr kt0 (${data_root}/icl/lr_kt0: rgb/, livingRoom0*.gt.sim, normal/).
# GT: icl/living_room_obj_mtl/living-room.obj. Protocol: evaluate with eval=visibility.
_target_: ncsdf.data.modules.icl.ICLDataModule
data_root: ${oc.env:NCSDF_DATA,data}
trajectory: 0
pose_format: sim          # sim (exact, fy<0 convention) or freiburg (TUM)
normal_dir: normal
depth_dir: null
frame_stride: 10          # every 10th frame
max_frames: null
norm_margin: 3.0          # MonoSDF normalisation: scale = 2 / (camera extent + norm_margin)
pose_to_world: null      # freiburg only: 4x4 TUM world -> living-room.obj frame
gt_mesh: null             # default <data_root>/icl/living_room_obj_mtl/living-room.obj
val_views: 2
