"""Entry point: `python launch.py [overrides]` composes ncsdf/conf/ and hands it to ncsdf.train.run."""

import hydra
from omegaconf import DictConfig

from ncsdf.train import run


@hydra.main(version_base="1.3", config_path="ncsdf/conf", config_name="config")
def main(cfg: DictConfig) -> float | None:
    return run(cfg)


if __name__ == "__main__":
    main()
