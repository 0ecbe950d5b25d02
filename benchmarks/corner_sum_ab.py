"""The grid's weighted corner sum as `corner_sum` (B, the code's) against plain `torch.bmm` (A), step by step in one
process: `benchmarks/step_ab.py` with A's renders run through torch.bmm.

    python benchmarks/corner_sum_ab.py --fresh-batches --steps 40            # the default config, stage 2
    python benchmarks/corner_sum_ab.py --fresh-batches --steps 40 --stage 1
    python benchmarks/corner_sum_ab.py dataset=analytic/tiny schedule=paper +row=ours --steps 8

Both systems start from the same weights and train on the same batches; the two are bitwise the same computation
(tests/test_corner_sum.py), so both last losses printed are equal, and only the times differ. Arguments as
step_ab.py's, without its two override lists (A and B are the same config).
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import step_ab  # the benchmarks folder is not a package

from ncsdf.models import grid_encoding
from ncsdf.models.corner_sum import corner_sum

_use_bmm = False
calls = {"bmm": 0, "corner_sum": 0}  # how often each ran: A's renders must have run bmm, B's corner_sum


def _either(w: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    name = "bmm" if _use_bmm else "corner_sum"
    calls[name] += 1
    return torch.bmm(w, v) if _use_bmm else corner_sum(w, v)


def _with_bmm(render):
    """`render` with the grid's corner sum as torch.bmm: the graph it records then differentiates through bmm."""

    def wrapped(*args, **kwargs):
        global _use_bmm
        _use_bmm = True
        try:
            return render(*args, **kwargs)
        finally:
            _use_bmm = False

    return wrapped


def main(argv: list[str]) -> None:
    build, built = step_ab.build, []

    def build_a_with_bmm(*args, **kwargs):
        cfg, system, optimizer, shared = build(*args, **kwargs)
        if not built:  # the first system step_ab builds is A
            system.render = _with_bmm(system.render)
        built.append(system)
        return cfg, system, optimizer, shared

    grid_encoding.corner_sum, step_ab.build = _either, build_a_with_bmm
    try:
        step_ab.main(["", "", *argv])
    finally:
        grid_encoding.corner_sum, step_ab.build = corner_sum, build


if __name__ == "__main__":
    main(sys.argv[1:])
