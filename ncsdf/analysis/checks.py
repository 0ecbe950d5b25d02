"""The checks every analysis makes before its long work, so that bad input is one clear error (naming the file
and the problem) and never a traceback half-way: the path is a run directory, the run has what the analysis
reads (mesh, checkpoint, GT mesh), and an output file is new (an analysis never overwrites one)."""

from __future__ import annotations

from pathlib import Path

import cv2

from ncsdf.run_dir import CONFIG, MESH, LoadedRun, checkpoint_path


class AnalysisError(ValueError):
    """Bad input of an analysis: the message names the file and the problem."""


def require_run(run_dir: Path) -> Path:
    """`run_dir`, if it is a directory written by launch.py (it holds config_resolved.yaml)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise AnalysisError(f"{run_dir}: no such run directory")
    if not (run_dir / CONFIG).is_file():
        raise AnalysisError(f"{run_dir / CONFIG}: missing; {run_dir} is not a run directory written by launch.py")
    return run_dir


def require_mesh(run_dir: Path) -> Path:
    """The run's final mesh.ply."""
    mesh = require_run(run_dir) / MESH
    if not mesh.is_file():
        raise AnalysisError(f"{mesh}: missing; the run has no final mesh (it did not finish, or the export was off)")
    return mesh


def require_checkpoint(run_dir: Path) -> Path:
    """The run's last checkpoint (the analyses that render or extract need the trained weights)."""
    ckpt = checkpoint_path(require_run(run_dir))
    if not ckpt.is_file():
        raise AnalysisError(f"{ckpt}: missing; the run has no checkpoint to load its trained weights from")
    return ckpt


def require_gt_mesh(run: LoadedRun) -> Path:
    """The GT mesh of a loaded run's scene."""
    path = run.scene.gt_mesh_path
    if path is None:
        raise AnalysisError(f"{run.path / CONFIG}: scene {run.scene.name} has no GT mesh to compare with")
    return Path(path)


def require_new_image(path: Path) -> Path:
    """`path`, if no file is there yet and OpenCV writes its image format."""
    path = require_new(path)
    if not cv2.haveImageWriter(str(path)):
        raise AnalysisError(f"{path}: OpenCV cannot write images of this format; use .png or .jpg")
    return path


def require_new(path: Path) -> Path:
    """`path`, if no file is there yet: an analysis never overwrites an earlier output."""
    path = Path(path)
    if path.exists():
        raise AnalysisError(f"{path}: already exists; remove it or write elsewhere (--out)")
    return path
