"""The training command: `ncsdf-train [overrides]` once installed, `python launch.py [overrides]` in a checkout.

Hydra composes the package's own conf/ (ncsdf.config_dir: the folder next to this file, so an installed ncsdf
reads the configs it ships, a checkout its working tree's) and ncsdf.train.run trains the result. The path is
absolute: a relative config_path in a module would make Hydra look for a `pkg://` config package, which
needs a conf/__init__.py.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from ncsdf.config_dir import CONFIG_DIR
from ncsdf.train import run


@hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name="config")
def main(cfg: DictConfig) -> float | None:
    return run(cfg)


if __name__ == "__main__":
    main()
