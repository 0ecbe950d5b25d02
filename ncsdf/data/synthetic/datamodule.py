"""SyntheticDataModule: the bundled synthetic room, generated once into a cache and read back
through the MonoSDF reader like any real scene."""

from __future__ import annotations

from pathlib import Path

from ncsdf.data.datamodule import SceneDataModule
from ncsdf.data.readers.monosdf import read_monosdf
from ncsdf.data.scene import Scene, SceneError
from ncsdf.data.synthetic.generate import ensure_scene
from ncsdf.data.synthetic.params import SyntheticParams, SyntheticParamsError


class SyntheticDataModule(SceneDataModule):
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
        return read_monosdf(root, name=f"synthetic_{root.name}")
