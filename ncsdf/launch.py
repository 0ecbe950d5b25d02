"""The training command: `ncsdf-train [overrides]` once installed, `python launch.py [overrides]` in a checkout.

Hydra composes the package's own conf/ (ncsdf.config_dir: the folder next to this file, so an installed ncsdf
reads the configs it ships, a checkout its working tree's) and ncsdf.train.run trains the result. The path is
absolute: a relative config_path in a module would make Hydra look for a `pkg://` config package, which
needs a conf/__init__.py.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from ncsdf.config_dir import CONFIG_DIR
from ncsdf.extras import MissingExtraError
from ncsdf.train import run


def missing_extra(exc: BaseException) -> MissingExtraError | None:
    """The MissingExtraError behind `exc`, if any (Hydra's instantiate wraps what a factory raises)."""
    while exc is not None:
        if isinstance(exc, MissingExtraError):
            return exc
        exc = exc.__cause__
    return None


def train(cfg: DictConfig) -> float | None:
    """`run(cfg)`; a selected feature whose optional extra is not installed ends the command with one line
    naming the extra (exit status 1) instead of a traceback."""
    try:
        return run(cfg)
    except Exception as exc:
        missing = missing_extra(exc)
        if missing is None:
            raise
        print(f"error: {missing}", file=sys.stderr)
        raise SystemExit(1) from None


@hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    return train(cfg)


if __name__ == "__main__":
    main()
