"""Command line: `python -m ncsdf.data.synthetic --out DIR [--preset hd] [--seed 0] [--views 48] ...`.

Every SyntheticParams field is a flag (`--bias-mode none`, `--noise-sigma 0.1`, ...); `--views` is
short for `--n-views`. The scene is written to DIR/<name with parameter hash>, reused if present.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import fields
from pathlib import Path

from ncsdf.data.synthetic.generate import MANIFEST, ensure_scene
from ncsdf.data.synthetic.params import PRESETS, SyntheticParams, SyntheticParamsError, preset


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m ncsdf.data.synthetic", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="cache directory; the scene folder is created inside")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="quick", help="quick (default) or hd (200 views, 384x384)")
    parser.add_argument("--force", action="store_true", help="regenerate even if the scene is cached")
    for f in fields(SyntheticParams):
        flags = [f"--{f.name.replace('_', '-')}"] + (["--views"] if f.name == "n_views" else [])
        kind = {"int": int, "float": float, "str": str}[f.type if isinstance(f.type, str) else f.type.__name__]
        parser.add_argument(*flags, dest=f.name, type=kind, default=None, help=f"default {f.default!r}")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    overrides = {f.name: getattr(args, f.name) for f in fields(SyntheticParams) if getattr(args, f.name) is not None}
    try:
        params = preset(args.preset, **overrides)
    except SyntheticParamsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    target = args.out / params.folder_name()
    if args.force and (target / MANIFEST).is_file():
        (target / MANIFEST).unlink()
    cached = (target / MANIFEST).is_file()
    t0 = time.perf_counter()
    root = ensure_scene(params, args.out)
    dt = time.perf_counter() - t0
    print(f"{'reused cached' if cached else 'wrote'} synthetic scene {root} "
          f"({params.n_views} views, {params.width}x{params.height}) in {dt:.1f} s")
    return 0
