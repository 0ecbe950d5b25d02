"""Any scene in sdfstudio format (`meta_data.json`), e.g. sdfstudio's ScanNet/Replica/Tanks conversions."""

from __future__ import annotations

from pathlib import Path

from ncsdf.data.modules.base import SceneDataModule
from ncsdf.data.readers.sdfstudio import read_sdfstudio
from ncsdf.data.scene import Scene


class SDFStudioDataModule(SceneDataModule):
    """One sdfstudio scene folder; `gt_mesh` (metric/GT frame, the target of `worldtogt`) enables evaluation."""

    DEPTH_FILES = "a mono_depth_path per frame in meta_data.json"

    def __init__(self, root: str, gt_mesh: str | None = None, name: str | None = None,
                 **base_kwargs) -> None:
        super().__init__(**base_kwargs)
        self.root, self.gt_mesh, self.name = root, gt_mesh, name

    def load_scene(self) -> Scene:
        return read_sdfstudio(Path(self.root).expanduser(), name=self.name, load_depth=self.load_depth,
                              gt_mesh=self.gt_mesh)
