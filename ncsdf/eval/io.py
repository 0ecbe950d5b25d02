"""Loading meshes for evaluation, with one clear error per bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh


class MeshEvalError(ValueError):
    """Bad evaluation input: the message names the file and the problem."""


def load_mesh(path: str | Path, need_faces: bool = True) -> trimesh.Trimesh:
    """Read a triangle mesh (any format trimesh reads) without processing it.

    Vertices are kept as written (no merging) because the `vertices` point set is defined on the
    file's vertices. `need_faces=False` accepts a point cloud (vertices only).
    """
    path = Path(path)
    if not path.is_file():
        raise MeshEvalError(f"{path}: mesh file does not exist")
    try:
        loaded = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # noqa: BLE001 - any reader failure gets one clear message
        raise MeshEvalError(f"{path}: cannot be read as a mesh ({type(exc).__name__}: {exc})") from None
    if isinstance(loaded, trimesh.PointCloud):
        loaded = trimesh.Trimesh(vertices=loaded.vertices, faces=np.zeros((0, 3), int), process=False)
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshEvalError(f"{path}: does not contain a triangle mesh (got {type(loaded).__name__})")
    return check_mesh(loaded, str(path), need_faces)


def check_mesh(mesh: trimesh.Trimesh, where: str, need_faces: bool = True) -> trimesh.Trimesh:
    """Reject empty or non-finite meshes with a message naming `where`."""
    if len(mesh.vertices) == 0:
        raise MeshEvalError(f"{where}: mesh is empty (no vertices)")
    if need_faces and len(mesh.faces) == 0:
        raise MeshEvalError(f"{where}: mesh has no faces (this protocol/point set needs triangles)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshEvalError(f"{where}: mesh has non-finite vertex coordinates")
    if len(mesh.faces) and (mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices)):
        raise MeshEvalError(f"{where}: faces index vertices that do not exist")
    return mesh
