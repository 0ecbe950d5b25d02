# Uniform random pixels over all training images (NeuS / MonoSDF).
_target_: ncsdf.data.samplers.RandomPixelSampler
_partial_: true
seed: ${seed}
images_per_batch: null   # null: pixels of all images; k: each batch from k random images (MonoSDF: 1)
