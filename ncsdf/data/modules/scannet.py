"""ScanNet scenes as preprocessed by MonoSDF (scan1..scan4), with the monosdf evaluation assets."""

from __future__ import annotations

from pathlib import Path

from ncsdf.data.modules.base import SceneDataModule
from ncsdf.data.readers.monosdf import read_monosdf
from ncsdf.data.scene import Scene, SceneError

# MonoSDF's folder names for the four ScanNet scenes of the paper (and of ManhattanSDF).
SCANNET_SCANS = {"scene0050_00": "scan1", "scene0084_00": "scan2", "scene0580_00": "scan3", "scene0616_00": "scan4"}
DOWNLOAD_HINT = (
    "download MonoSDF's preprocessed ScanNet (https://s3.eu-central-1.amazonaws.com/avg-projects/monosdf/data/"
    "scannet.tar, from MonoSDF's scripts/download_dataset.sh) and extract it so that "
    "<data_root>/scannet/scan1/cameras.npz exists; set NCSDF_DATA or dataset.data_root to <data_root>"
)


def scannet_paths(data_root: str | Path, scene_id: str) -> tuple[Path, Path]:
    """(scene folder, GT mesh) in MonoSDF's layout: scannet/scanN/ and scannet/GTmesh_lowres/<0050_00>.obj."""
    if scene_id not in SCANNET_SCANS:
        raise SceneError(f"unknown ScanNet scene {scene_id!r}; expected one of {', '.join(SCANNET_SCANS)}")
    base = Path(data_root).expanduser() / "scannet"
    return base / SCANNET_SCANS[scene_id], base / "GTmesh_lowres" / f"{scene_id[len('scene'):]}.obj"


class ScanNetDataModule(SceneDataModule):
    """One MonoSDF-format ScanNet scene; sets the GT mesh and the evaluation cameras (pose/, intrinsic/)
    for the monosdf protocol (`eval=monosdf`, which the ScanNet dataset configs select)."""

    DEPTH_FILES = "NNNNNN_depth.npy beside each NNNNNN_rgb.png (MonoSDF's ScanNet format)"

    def __init__(self, data_root: str = "data", scene_id: str = "scene0050_00",
                 require_eval_assets: bool = True, **base_kwargs) -> None:
        super().__init__(**base_kwargs)
        self.data_root, self.scene_id = data_root, scene_id
        self.require_eval_assets = require_eval_assets

    def load_scene(self) -> Scene:
        root, gt = scannet_paths(self.data_root, self.scene_id)
        if not (root / "cameras.npz").is_file():
            raise SceneError(f"{root}: ScanNet {self.scene_id} not found ({root / 'cameras.npz'} is missing); "
                             + DOWNLOAD_HINT)
        scene = read_monosdf(root, name=self.scene_id, load_depth=self.load_depth)
        pose_dir, k_file = root / "pose", root / "intrinsic" / "intrinsic_color.txt"
        if self.require_eval_assets:
            for path, what in ((gt, "GT mesh (GTmesh_lowres/<id>.obj of MonoSDF's scannet.tar)"),
                               (pose_dir, "pose/ folder (ScanNet poses, used by the monosdf protocol)"),
                               (k_file, "colour intrinsics (intrinsic/intrinsic_color.txt)")):
                if not path.exists():
                    raise SceneError(f"{path}: missing {what}; {DOWNLOAD_HINT} "
                                     "(or set dataset.require_eval_assets=false to train without evaluation)")
        scene.gt_mesh_path = gt if gt.is_file() else None
        scene.eval_cameras_path = root if pose_dir.is_dir() and k_file.is_file() else None
        return scene
