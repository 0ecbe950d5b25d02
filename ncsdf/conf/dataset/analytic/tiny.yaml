# Tiny analytic room (box room + one box, exact normals as priors), for tests and smoke runs.
_target_: ncsdf.data.modules.analytic.AnalyticRoomDataModule
num_views: 16
width: 48
height: 36
seed: ${seed}
val_views: 2
