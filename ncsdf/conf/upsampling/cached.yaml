# The NeuS up-sampling reads a coarse grid of the SDF, re-evaluated from the network every few training steps,
# instead of the network (our choice, not the paper's; upsampling=network: the network, as NeuS). The rendered
# samples, the losses and the mesh still use the network (validation's up-sampling reads the grid too).
# ncsdf/render/sdf_cache.py; docs/results.md, "Up-sampling from a cached SDF".
_target_: ncsdf.render.sdf_cache.UpsamplingSDFCache
resolution: 40       # vertices per axis over the [-1, 1]^3 box: 0.05 apart, 3x finer than 12 coarse samples per ray
refresh_every: 20    # training steps between re-evaluations (40^3 = 64,000 points each, ~0.3 s on 2 CPU cores)
bound: 1.0           # the box the rays are clipped to (ncsdf.render.rays.near_far_from_box)
chunk: 32768         # points per network call while refreshing
