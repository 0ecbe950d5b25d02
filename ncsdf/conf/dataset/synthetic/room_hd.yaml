# GPU-sized synthetic room: 200 views at 384 x 384 (generation takes ~20 min on 2 CPU cores, once).
defaults:
  - /dataset/synthetic/room@_here_
  - _self_
params:
  width: 384
  height: 384
  n_views: 200
