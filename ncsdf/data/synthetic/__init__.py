"""Bundled synthetic indoor benchmark: an exact analytic room, rendered views and simulated
monocular priors, written in the MonoSDF format (read it back with `read_monosdf`).

    from ncsdf.data.synthetic import SyntheticParams, ensure_scene
    root = ensure_scene(SyntheticParams(seed=0), Path(".cache/synthetic"))
"""

from ncsdf.data.synthetic.generate import ensure_scene, generate_scene
from ncsdf.data.synthetic.params import PRESETS, SyntheticParams, SyntheticParamsError, preset

__all__ = ["PRESETS", "SyntheticParams", "SyntheticParamsError", "ensure_scene", "generate_scene", "preset"]
