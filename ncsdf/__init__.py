"""ncsdf: neural SDF reconstruction of indoor scenes (NC-SDF, CVPR 2024) on Lightning + Hydra."""

__version__ = "0.1.0"
