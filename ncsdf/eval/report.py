"""Text and JSON output of an evaluation: the one-row table and metrics.json."""

from __future__ import annotations

import json
from pathlib import Path

COLUMNS = (("acc", "Acc"), ("comp", "Comp"), ("prec", "Prec"), ("recall", "Recall"), ("fscore", "F-score"),
           ("chamfer", "Chamfer"), ("normal_consistency", "NC"))


def format_table(metrics: dict, label: str = "") -> str:
    """A header line and one row: distances in metres, rates in [0, 1]."""
    heads = (["mesh"] if label else []) + [h for _, h in COLUMNS]
    cells = ([label] if label else []) + [f"{metrics[k]:.4f}" for k, _ in COLUMNS]
    widths = [max(len(a), len(b)) for a, b in zip(heads, cells)]
    line = lambda xs: "  ".join(x.rjust(n) for x, n in zip(xs, widths))  # noqa: E731
    return line(heads) + "\n" + line(cells)


def write_json(payload: dict, path: str | Path) -> Path:
    """Write `payload` as indented JSON, creating the parent folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, sort_keys=False, default=_jsonable) + "\n")
    return path


def _jsonable(obj):
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")
