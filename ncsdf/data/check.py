"""`ncsdf-check-data DIR`: detect a scene folder's format, load it with the same reader and checks
training uses, and print a summary (frames, resolution, cameras, prior statistics)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from ncsdf.data.scene import Scene, SceneError

FORMATS = ("monosdf", "sdfstudio", "icl")


def detect_format(root: Path) -> str:
    """sdfstudio (meta_data.json), MonoSDF (cameras.npz) or ICL-NUIM (rgb/ plus a .gt.sim/.gt.freiburg)."""
    if not root.is_dir():
        raise SceneError(f"{root}: scene directory does not exist")
    if (root / "meta_data.json").is_file():
        return "sdfstudio"
    if (root / "cameras.npz").is_file():
        return "monosdf"
    if (root / "rgb").is_dir() and (any(root.glob("*.gt.sim")) or any(root.glob("*.gt.freiburg"))):
        return "icl"
    raise SceneError(f"{root}: unknown format: no meta_data.json (sdfstudio), cameras.npz (MonoSDF) or "
                     "rgb/ + *.gt.sim / *.gt.freiburg (ICL-NUIM)")


def load(root: Path, fmt: str, pose_format: str = "sim", normal_dir: str = "normal") -> Scene:
    if fmt == "monosdf":
        from ncsdf.data.readers.monosdf import read_monosdf

        return read_monosdf(root)
    if fmt == "sdfstudio":
        from ncsdf.data.readers.sdfstudio import read_sdfstudio

        return read_sdfstudio(root)
    from ncsdf.data.readers.icl import read_icl

    if pose_format == "sim" and not any(root.glob("*.gt.sim")):
        pose_format = "freiburg"
    return read_icl(root, pose_format=pose_format, normal_dir=normal_dir)


def summary(scene: Scene, fmt: str, seconds: float) -> str:
    """Human-readable report of a loaded scene."""
    K = scene.K
    centers = scene.c2w[:, :3, 3]
    world = scene.camera_centers_world()
    scale = float(np.cbrt(abs(np.linalg.det(scene.scale_mat[:3, :3]))))
    lines = [
        f"format:        {fmt}",
        f"scene:         {scene.name} ({scene.root})",
        f"frames:        {scene.num_images}",
        f"resolution:    {scene.width} x {scene.height} (W x H)",
        f"fx, fy:        {K[:, 0, 0].min():.2f}..{K[:, 0, 0].max():.2f}, {K[:, 1, 1].min():.2f}..{K[:, 1, 1].max():.2f}",
        f"cx, cy:        {K[:, 0, 2].min():.2f}..{K[:, 0, 2].max():.2f}, {K[:, 1, 2].min():.2f}..{K[:, 1, 2].max():.2f}",
        f"cameras (norm):  min {np.round(centers.min(0), 3).tolist()} max {np.round(centers.max(0), 3).tolist()}",
        f"cameras (world): min {np.round(world.min(0), 3).tolist()} max {np.round(world.max(0), 3).tolist()}",
        f"scale_mat:     metric metres per normalized unit {scale:.4f}, translation "
        f"{np.round(scene.scale_mat[:3, 3], 3).tolist()}",
    ]
    ex = scene.extras
    if "normal_norm_mean" in ex:
        lines.append(f"normal prior:  |n| mean {ex['normal_norm_mean']:.4f}, range {ex['normal_norm_min']:.4f}.."
                     f"{ex['normal_norm_max']:.4f} (decoded from [0,1], before renormalising)")
    n = scene.normals.reshape(-1, 3)
    lines.append(f"normal comps:  x {n[:, 0].min():.3f}..{n[:, 0].max():.3f}, y {n[:, 1].min():.3f}.."
                 f"{n[:, 1].max():.3f}, z {n[:, 2].min():.3f}..{n[:, 2].max():.3f} (camera frame); "
                 f"facing camera (z<0) {float((n[:, 2] < 0).mean()) * 100:.1f}%")
    if scene.depths is not None:
        d = scene.depths
        lines.append(f"depth prior:   range {d.min():.4f}..{d.max():.4f}, mean {d.mean():.4f}")
    else:
        lines.append("depth prior:   none")
    lines.append(f"images:        mean rgb {np.round(scene.images.reshape(-1, 3).mean(0), 3).tolist()}")
    lines.append(f"GT mesh:       {scene.gt_mesh_path or 'none'}")
    lines.append(f"loaded in:     {seconds:.2f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="ncsdf-check-data", description=__doc__)
    p.add_argument("root", type=Path, help="scene folder")
    p.add_argument("--format", choices=("auto",) + FORMATS, default="auto")
    p.add_argument("--pose-format", choices=("sim", "freiburg"), default="sim", help="ICL-NUIM trajectory file")
    p.add_argument("--normal-dir", default="normal", help="ICL-NUIM normal prior folder")
    args = p.parse_args(argv)
    try:
        fmt = detect_format(args.root) if args.format == "auto" else args.format
        t0 = time.perf_counter()
        scene = load(args.root, fmt, args.pose_format, args.normal_dir)
        print(summary(scene, fmt, time.perf_counter() - t0))
    except SceneError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
