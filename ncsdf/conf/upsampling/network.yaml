# @package _global_
# The NeuS up-sampling reads the network's SDF at the coarse samples and each round's new ones (NeuS, the paper).
upsampling: null
