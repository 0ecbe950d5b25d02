# Exact-GT scenes (synthetic, ICL-NUIM): keep points of each mesh seen unoccluded by some training
# camera (a depth test against that mesh's own rendered depth), then compare surface samples.
_target_: ncsdf.callbacks.evaluate.Evaluate
protocol: visibility
threshold: 0.05
points: surface
num_surface_points: 200000
seed: 0
near: 0.05
depth_tolerance: 0.02
visibility_cull_backfaces: false
device: auto
write_pictures: true
