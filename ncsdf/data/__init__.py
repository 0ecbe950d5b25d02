"""Scenes, on-disk readers, DataModules and pixel samplers."""

from ncsdf.data.scene import Scene, SceneError

__all__ = ["Scene", "SceneError"]
