"""LightningDataModules: one per dataset kind, all built on `SceneDataModule` (modules/base.py)."""
