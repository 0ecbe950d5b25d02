# @package _global_
# The fast paths as conf/config.yaml sets them (hidden_precision, softplus: auto; fused Adam; the up-sampling from
# the cached SDF). compute=exact returns to the plain computation in one override.
