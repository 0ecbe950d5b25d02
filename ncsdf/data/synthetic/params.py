"""All parameters of the synthetic indoor scene generator, validated, hashable, with presets."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, fields, replace

GENERATOR_VERSION = "1"  # bump when the generator's output changes for the same parameters


class SyntheticParamsError(ValueError):
    """A generator parameter is out of range; the message names it."""


@dataclass(frozen=True)
class SyntheticParams:
    """Generator parameters. Defaults are the quick CPU scene (48 views at 160 x 120).

    Layout, sizes, materials and camera path all derive from `seed`. Prior strengths:
    `normal_blur_sigma` and `depth_blur_sigma` are Gaussian sigmas as a fraction of the image
    width (so the blur is the same at any resolution); angles are in degrees.
    """

    seed: int = 0
    width: int = 160
    height: int = 120
    n_views: int = 48
    fov_deg: float = 70.0  # horizontal field of view
    supersample: int = 2  # colour is averaged over supersample^2 rays per pixel; 1 disables
    # Room (metres); the seed jitters each side by up to room_jitter (fraction).
    room_length: float = 5.0
    room_width: float = 4.0
    room_height: float = 2.7
    room_jitter: float = 0.04
    # Camera path: a loop inside the room, looking around.
    camera_height: float = 1.5
    camera_clearance: float = 0.3  # minimum distance from any surface
    path_margin: float = 1.0  # distance of the loop from the walls
    # Monocular normal prior simulator.
    bias_mode: str = "view"  # 'view': view-dependent bias + rotation field; 'none': blur and noise only
    normal_blur_sigma: float = 0.012
    bias_deg: float = 22.0  # tilt toward the camera at a fully grazing angle
    bias_exponent: float = 1.5  # tilt = bias_deg * (angle / 90 deg) ** bias_exponent
    rotation_field_deg: float = 6.0  # RMS angle of the smooth per-image rotation field
    noise_sigma: float = 0.08  # per-pixel Gaussian noise on the normal vector components
    # Monocular depth prior: a * blur(z) + b per image, with unknown a, b.
    depth_blur_sigma: float = 0.01
    depth_scale_min: float = 0.3
    depth_scale_max: float = 1.0
    depth_shift_max: float = 0.5
    depth_noise_sigma: float = 0.01  # relative to depth
    preview_views: int = 4

    def __post_init__(self) -> None:
        problems = []
        for name in ("width", "height", "n_views"):
            if getattr(self, name) < 1:
                problems.append(f"{name} must be >= 1, got {getattr(self, name)}")
        if min(self.width, self.height) < 8:
            problems.append(f"image must be at least 8x8 px, got {self.width}x{self.height}")
        if not 10.0 <= self.fov_deg <= 140.0:
            problems.append(f"fov_deg must be in [10, 140], got {self.fov_deg}")
        if self.supersample < 1 or self.supersample > 4:
            problems.append(f"supersample must be in 1..4, got {self.supersample}")
        if not (3.0 <= self.room_length <= 12.0 and 3.0 <= self.room_width <= 12.0):
            problems.append(f"room_length/room_width must be in [3, 12] m, got {self.room_length}, {self.room_width}")
        if not 2.2 <= self.room_height <= 5.0:
            problems.append(f"room_height must be in [2.2, 5] m, got {self.room_height}")
        if not 0.0 <= self.room_jitter <= 0.1:
            problems.append(f"room_jitter must be in [0, 0.1], got {self.room_jitter}")
        if not 1.1 <= self.camera_height <= self.room_height - 0.5:
            problems.append(f"camera_height must be in [1.1, room_height - 0.5], got {self.camera_height}")
        if not 0.05 <= self.camera_clearance <= 0.8:
            problems.append(f"camera_clearance must be in [0.05, 0.8] m, got {self.camera_clearance}")
        if not 0.5 <= self.path_margin <= min(self.room_length, self.room_width) / 2 - 0.3:
            problems.append(f"path_margin must be in [0.5, min(room sides)/2 - 0.3] m, got {self.path_margin}")
        if self.bias_mode not in ("view", "none"):
            problems.append(f"bias_mode must be 'view' or 'none', got {self.bias_mode!r}")
        for name in ("normal_blur_sigma", "depth_blur_sigma"):
            if not 0.0 <= getattr(self, name) <= 0.1:
                problems.append(f"{name} must be in [0, 0.1] (fraction of image width), got {getattr(self, name)}")
        if not 0.0 <= self.bias_deg <= 60.0:
            problems.append(f"bias_deg must be in [0, 60], got {self.bias_deg}")
        if not 0.1 <= self.bias_exponent <= 10.0:
            problems.append(f"bias_exponent must be in [0.1, 10], got {self.bias_exponent}")
        if not 0.0 <= self.rotation_field_deg <= 45.0:
            problems.append(f"rotation_field_deg must be in [0, 45], got {self.rotation_field_deg}")
        if not 0.0 <= self.noise_sigma <= 1.0:
            problems.append(f"noise_sigma must be in [0, 1], got {self.noise_sigma}")
        if not 0.0 < self.depth_scale_min <= self.depth_scale_max:
            problems.append(f"need 0 < depth_scale_min <= depth_scale_max, got {self.depth_scale_min}, {self.depth_scale_max}")
        if self.depth_shift_max < 0 or self.depth_noise_sigma < 0:
            problems.append("depth_shift_max and depth_noise_sigma must be >= 0")
        if self.preview_views < 0:
            problems.append(f"preview_views must be >= 0, got {self.preview_views}")
        if problems:
            raise SyntheticParamsError("invalid synthetic scene parameters: " + "; ".join(problems))

    def to_dict(self) -> dict:
        return asdict(self)

    def key(self) -> str:
        """Short hash of all parameters and the generator version: the cache key."""
        blob = json.dumps({"version": GENERATOR_VERSION, **self.to_dict()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]

    def folder_name(self) -> str:
        return f"synthetic_s{self.seed}_{self.width}x{self.height}_n{self.n_views}_{self.bias_mode}_{self.key()}"

    def with_updates(self, **changes) -> "SyntheticParams":
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise SyntheticParamsError(f"unknown synthetic scene parameters: {sorted(unknown)}")
        return replace(self, **changes)


PRESETS: dict[str, dict] = {
    "quick": {},
    "hd": {"width": 384, "height": 384, "n_views": 200},
}


def preset(name: str, **overrides) -> SyntheticParams:
    """Parameters of a named preset ('quick' = defaults, 'hd' = 200 views at 384x384) with overrides."""
    if name not in PRESETS:
        raise SyntheticParamsError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return SyntheticParams().with_updates(**{**PRESETS[name], **overrides})
