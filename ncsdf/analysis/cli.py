"""`ncsdf-analyze SUBCOMMAND RUN ...`: the analyses of finished runs, one subcommand per module of this package.

    ncsdf-analyze normals RUN [RUN ...] [--every 4]
    ncsdf-analyze regions RUN [RUN ...] [--threshold 0.05]
    ncsdf-analyze cross-section RUN [RUN ...] [--z 0.6 1.2] [--names A B] [--out cross_section.png]
    ncsdf-analyze fscore-vs-time RUN [RUN ...] [--out fscore_vs_time.png]
    ncsdf-analyze mesh-resolution RUN [--resolutions 160 256]

Tables go to stdout as JSON lines, progress to stderr. Bad input (a folder that is not a run, a run without the
mesh or checkpoint the analysis reads, an output file that already exists) is one error line and exit status 2;
nothing is ever overwritten.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from ncsdf.analysis import cross_section, fscore_vs_time, mesh_resolution, normals, regions
from ncsdf.analysis.checks import (AnalysisError, require_checkpoint, require_gt_mesh, require_mesh, require_new,
                                   require_new_image, require_run)
from ncsdf.data.scene import SceneError
from ncsdf.eval.io import MeshEvalError, load_mesh
from ncsdf.run_dir import MESH, MESHES, exported_meshes, load_run


def emit(row: dict) -> None:
    """One JSON line on stdout, printed around any progress bar."""
    tqdm.write(json.dumps(row), file=sys.stdout)
    sys.stdout.flush()


def positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def run_normals(args: argparse.Namespace) -> None:
    for run in args.runs:
        require_checkpoint(run)
    for run in args.runs:
        emit(normals.normal_errors(run, args.every))


def run_regions(args: argparse.Namespace) -> None:
    for run in args.runs:
        require_mesh(run)
    for run in tqdm(args.runs, desc="runs", leave=False, disable=None):
        emit(regions.breakdown(run, args.threshold))


def run_cross_section(args: argparse.Namespace) -> None:
    if len(args.runs) > len(cross_section.COLORS):
        raise AnalysisError(f"at most {len(cross_section.COLORS)} runs per picture, got {len(args.runs)}")
    if args.names and len(args.names) != len(args.runs):
        raise AnalysisError(f"--names gives {len(args.names)} names for {len(args.runs)} runs")
    out = require_new_image(args.out)
    meshes = [require_mesh(run) for run in args.runs]
    gt = load_mesh(require_gt_mesh(load_run(args.runs[0], load_weights=False)))
    preds = [load_mesh(mesh) for mesh in meshes]
    names = args.names or [run.resolve().name for run in args.runs]
    cross_section.write_image(out, cross_section.cross_sections(gt, preds, names, args.z))
    print(f"wrote {out}")


def run_fscore_vs_time(args: argparse.Namespace) -> None:
    out = require_new_image(args.out)
    table = require_new(out.with_suffix(".csv"))
    names = [require_run(run).resolve().name for run in args.runs]
    if len(set(names)) < len(names):
        raise AnalysisError(f"runs of the same folder name ({', '.join(names)}): the plot's lines need distinct names")
    for run in args.runs:
        if not exported_meshes(run):
            raise AnalysisError(f"{run}: no exported meshes ({MESH} or {MESHES}/step_*.ply, each with its .json sidecar)")
    series = {}
    for name, run in zip(names, args.runs):
        series[name] = []
        for row in fscore_vs_time.score_run(run):
            emit(row)
            series[name].append(row)
    fscore_vs_time.plot(series, out)
    fscore_vs_time.write_csv([row for rows in series.values() for row in rows], table)
    print(f"wrote {out} and {table}")


def run_mesh_resolution(args: argparse.Namespace) -> None:
    require_checkpoint(args.run)
    for row in mesh_resolution.resolution_rows(args.run, args.resolutions):
        emit(row)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ncsdf-analyze", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True, metavar="SUBCOMMAND")

    def command(name: str, module, handler):
        sub = commands.add_parser(name, help=module.__doc__.splitlines()[0], description=module.__doc__,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
        sub.set_defaults(handler=handler)
        return sub

    p = command("normals", normals, run_normals)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN")
    p.add_argument("--every", type=positive_int, default=4, help="use every n-th training view")

    p = command("regions", regions, run_regions)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN")
    p.add_argument("--threshold", type=float, default=0.05, help="F-score threshold in metres")

    p = command("cross-section", cross_section, run_cross_section)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN")
    p.add_argument("--z", nargs="+", type=float, default=[0.6, 1.2], help="section heights in metres")
    p.add_argument("--names", nargs="*", help="legend names (default: run folder names)")
    p.add_argument("--out", type=Path, default=Path("cross_section.png"))

    p = command("fscore-vs-time", fscore_vs_time, run_fscore_vs_time)
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN")
    p.add_argument("--out", type=Path, default=Path("fscore_vs_time.png"), help="the plot; the CSV goes next to it")

    p = command("mesh-resolution", mesh_resolution, run_mesh_resolution)
    p.add_argument("run", type=Path, metavar="RUN")
    p.add_argument("--resolutions", type=positive_int, nargs="+", default=[160, 256])
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        args.handler(args)
    except (AnalysisError, SceneError, MeshEvalError, OSError) as exc:
        print(f"ncsdf-analyze {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
