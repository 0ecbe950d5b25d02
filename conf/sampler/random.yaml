# Uniform random pixels over all training images (NeuS / MonoSDF).
_target_: ncsdf.data.samplers.RandomPixelSampler
_partial_: true
seed: ${seed}
