"""LightningModules: NeuSSystem (base) and, with normal compensation, NCSDFSystem."""

from ncsdf.systems.neus import NeuSSystem, NonFiniteLossError

__all__ = ["NeuSSystem", "NonFiniteLossError"]
