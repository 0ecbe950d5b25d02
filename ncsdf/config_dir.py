"""Where the Hydra config groups live: inside the package, so an installed ncsdf carries them."""

from pathlib import Path

CONFIG_DIR = Path(__file__).resolve().parent / "conf"
