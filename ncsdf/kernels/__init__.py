"""Hand-written kernels and fast paths that the compute policy (ncsdf/compute.py) puts in place of the plain
computation; each is tested against the plain expression it replaces."""
