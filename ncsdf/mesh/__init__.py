"""Mesh extraction from an SDF and the normalized -> metric world transform."""

from ncsdf.mesh.extract import extract_mesh, to_world

__all__ = ["extract_mesh", "to_world"]
