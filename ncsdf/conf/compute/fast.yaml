# How the numbers are computed (ncsdf/compute.py): every faster path. Fused Adam; with bf16 hidden layers
# (hidden_precision=bf16, or auto on a GPU with native bf16) also the fused Softplus where torch.compile builds
# kernels and bf16 feature rows. The up-sampling reads the cached SDF (the upsampling group's default).
_target_: ncsdf.compute.ComputePolicy.build
mode: fast
hidden_precision: ${hidden_precision}
accelerator: ${trainer.accelerator}   # whether the CPU or the GPU decides what runs fast
