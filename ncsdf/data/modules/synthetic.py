"""SyntheticDataModule: the bundled synthetic room, generated once into a cache and read back
through the MonoSDF reader like any real scene, plus the generator's exact normals and depths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ncsdf.data.modules.base import SceneDataModule
from ncsdf.data.readers.common import load_npy
from ncsdf.data.readers.monosdf import load_monosdf_normal, read_monosdf
from ncsdf.data.scene import Scene, SceneError
from ncsdf.data.synthetic.generate import ensure_scene
from ncsdf.data.synthetic.params import SyntheticParams, SyntheticParamsError


class SyntheticDataModule(SceneDataModule):
    DEPTH_FILES = "NNNNNN_depth.npy beside each NNNNNN_rgb.png (the generator writes them)"

    """`params` are SyntheticParams fields (seed, width, height, n_views, prior strengths, ...)."""

    def __init__(self, params: dict | None = None, cache_dir: str = "~/.cache/ncsdf/synthetic", **base_kwargs) -> None:
        super().__init__(**base_kwargs)
        self.params_dict = dict(params or {})
        self.cache_dir = Path(cache_dir).expanduser()

    def load_scene(self) -> Scene:
        try:
            params = SyntheticParams().with_updates(**self.params_dict)
        except SyntheticParamsError as exc:
            raise SceneError(f"dataset.params: {exc}") from None
        root = ensure_scene(params, self.cache_dir)
        scene = read_monosdf(root, name=f"synthetic_{root.name}", load_depth=self.load_depth)
        gt = [root / "gt" / f"{i:06d}" for i in range(scene.num_images)]
        scene.gt_normals = np.stack([load_monosdf_normal(Path(f"{p}_normal.npy"), scene.height, scene.width) for p in gt])
        scene.gt_depths = np.stack([load_npy(Path(f"{p}_depth.npy"), "GT depth") for p in gt]).astype(np.float32)
        scene.validate()
        return scene
