"""ICL-NUIM living room trajectories lr kt0..kt3 (TUM-compatible PNGs + `.gt.sim` poses + normal priors)."""

from __future__ import annotations

from pathlib import Path

from ncsdf.data.modules.base import SceneDataModule
from ncsdf.data.readers.icl import read_icl
from ncsdf.data.scene import Scene, SceneError

DOWNLOAD_HINT = (
    "download living_room_traj{k}_frei_png.tar.gz and living_room_obj_mtl.tar.gz from "
    "https://www.doc.ic.ac.uk/~ahanda/VaFRIC/iclnuim.html, extract them to <data_root>/icl/lr_kt{k}/ and "
    "<data_root>/icl/living_room_obj_mtl/, add normal priors as lr_kt{k}/normal/<frame>.npy "
    "(see docs/datasets.md), and set NCSDF_DATA or dataset.data_root to <data_root>"
)


class ICLDataModule(SceneDataModule):
    """One ICL-NUIM living-room trajectory; GT is `living-room.obj` (evaluated with `eval=visibility`)."""

    DEPTH_FILES = "<depth_dir>/<frame>.npy per frame (dataset.depth_dir)"

    def __init__(self, data_root: str = "data", trajectory: int = 0, pose_format: str = "sim",
                 normal_dir: str = "normal", depth_dir: str | None = None, frame_stride: int = 10,
                 max_frames: int | None = None, norm_margin: float = 3.0,
                 pose_to_world: list[list[float]] | None = None, gt_mesh: str | None = None,
                 **base_kwargs) -> None:
        super().__init__(**base_kwargs)
        if trajectory not in (0, 1, 2, 3):
            raise ValueError(f"ICL-NUIM living room has trajectories 0..3, got {trajectory}")
        self.data_root, self.trajectory, self.pose_format = data_root, trajectory, pose_format
        self.normal_dir, self.depth_dir = normal_dir, depth_dir
        self.frame_stride, self.max_frames, self.norm_margin = frame_stride, max_frames, norm_margin
        self.pose_to_world, self.gt_mesh = pose_to_world, gt_mesh

    def load_scene(self) -> Scene:
        base = Path(self.data_root).expanduser() / "icl"
        root = base / f"lr_kt{self.trajectory}"
        gt = Path(self.gt_mesh) if self.gt_mesh else base / "living_room_obj_mtl" / "living-room.obj"
        if not root.is_dir():
            raise SceneError(f"{root}: ICL-NUIM lr kt{self.trajectory} not found; "
                             + DOWNLOAD_HINT.format(k=self.trajectory))
        if not gt.is_file():
            raise SceneError(f"{gt}: missing GT mesh; " + DOWNLOAD_HINT.format(k=self.trajectory))
        if self.load_depth and not self.depth_dir:
            raise SceneError(f"{root}: depth=on needs the ICL depth priors' folder: set dataset.depth_dir "
                             "(<depth_dir>/<frame>.npy)")
        return read_icl(root, name=f"icl_lr_kt{self.trajectory}", pose_format=self.pose_format,
                        normal_dir=self.normal_dir, depth_dir=self.depth_dir if self.load_depth else None, frame_stride=self.frame_stride,
                        max_frames=self.max_frames, norm_margin=self.norm_margin,
                        pose_to_world=self.pose_to_world, gt_mesh=gt)
