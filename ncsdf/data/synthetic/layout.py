"""Seeded room layout: walls, door with handle, table with thin legs, chairs, shelf with books and
small objects, sofa, floor lamp with a thin pole, pictures, rug (a floor decal) and lights.

World frame (metric): x along the room length, y along its width, z up; the floor is z = 0 and
the room is centred at x = y = 0. Parts of one object touch but never overlap, so every vertex of
the concatenated GT mesh lies on the union's surface.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass, field

import numpy as np

from ncsdf.data.synthetic.geometry import Group, SceneGeometry
from ncsdf.data.synthetic.params import SyntheticParams
from ncsdf.data.synthetic.primitives import Box, Cylinder, RoomShell, Sphere, rot_z

UP = np.array([0.0, 0.0, 1.0])


@dataclass
class Decor:
    """Room-shell appearance and lights (what is not a primitive's own material)."""

    wall_color: np.ndarray
    ceiling_color: np.ndarray
    floor_color: np.ndarray
    rug_center: np.ndarray  # (2,) world xy
    rug_half: np.ndarray  # (2,)
    rug_yaw: float
    rug_colors: np.ndarray  # (4, 3)
    lights: np.ndarray  # (L, 3) world positions
    light_power: np.ndarray  # (L,)
    floor_seed: int = 0


@dataclass
class Room:
    """Everything the renderer needs: exact geometry, decor, and a summary for the manifest."""

    geometry: SceneGeometry
    decor: Decor
    size: np.ndarray  # (Lx, Ly, H)
    summary: dict = field(default_factory=dict)


class Frame:
    """A placement frame (origin, rotation) in which object parts are given in local coordinates."""

    def __init__(self, origin: np.ndarray, rotation: np.ndarray) -> None:
        self.origin = np.asarray(origin, dtype=np.float64)
        self.R = np.asarray(rotation, dtype=np.float64)

    def point(self, local: np.ndarray) -> np.ndarray:
        return self.origin + self.R @ np.asarray(local, dtype=np.float64)

    def sub(self, local_origin: np.ndarray, yaw: float = 0.0) -> "Frame":
        return Frame(self.point(local_origin), self.R @ rot_z(yaw))

    def box(self, lo: list[float], hi: list[float], **mat) -> Box:
        """Box spanning [lo, hi] in local coordinates."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        return Box(center=self.point((lo + hi) / 2), rotation=self.R, half=(hi - lo) / 2, **mat)

    def zcyl(self, xy: list[float], z0: float, z1: float, radius: float, **mat) -> Cylinder:
        """Cylinder along local z from z0 to z1."""
        return Cylinder(
            center=self.point([xy[0], xy[1], (z0 + z1) / 2]), rotation=self.R, radius=radius,
            half_length=(z1 - z0) / 2, **mat,
        )

    def ycyl(self, x: float, y0: float, y1: float, z: float, radius: float, **mat) -> Cylinder:
        """Cylinder along local y from y0 to y1 (e.g. a handle post sticking out of a wall)."""
        rot = self.R @ np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # local z -> frame y
        return Cylinder(center=self.point([x, (y0 + y1) / 2, z]), rotation=rot, radius=radius, half_length=(y1 - y0) / 2, **mat)


def _wall_frame(size: np.ndarray, wall: str) -> tuple[Frame, float]:
    """Frame at the wall's foot centre: local x along the wall, y into the room, z up; and wall length."""
    lx, ly = size[0] / 2, size[1] / 2
    inward = {"N": (0, -1, 0), "S": (0, 1, 0), "E": (-1, 0, 0), "W": (1, 0, 0)}[wall]
    n = np.array(inward, dtype=np.float64)
    along = np.cross(n, UP)
    origin = -n * np.array([lx, ly, 0.0])
    length = 2 * (ly if wall in ("E", "W") else lx)
    return Frame(origin, np.stack([along, n, UP], axis=1)), length


def _color(h: float, s: float, v: float) -> tuple[float, float, float]:
    return tuple(float(c) for c in colorsys.hsv_to_rgb(h % 1.0, np.clip(s, 0, 1), np.clip(v, 0, 1)))


def _wood(rng: np.random.Generator) -> tuple[float, float, float]:
    return _color(rng.uniform(0.05, 0.1), rng.uniform(0.45, 0.7), rng.uniform(0.35, 0.75))


class _Seeds:
    """Distinct texture seeds for each primitive."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> int:
        self.n += 1
        return self.n


def _door(frame: Frame, s0: float, hinge_left: bool, color, seeds: _Seeds) -> list:
    w, h, t = 0.9, 2.05, 0.03
    casing, ct = 0.07, 0.04
    metal = dict(material="metal", color=(0.75, 0.72, 0.68))
    parts = [
        frame.box([s0 - w / 2, 0, 0], [s0 + w / 2, t, h], material="door", color=color, tex_seed=seeds(), name="door_leaf"),
        frame.box([s0 - w / 2 - casing, 0, 0], [s0 - w / 2, ct, h], material="paint", color=color, tex_seed=seeds(), name="door_casing_l"),
        frame.box([s0 + w / 2, 0, 0], [s0 + w / 2 + casing, ct, h], material="paint", color=color, tex_seed=seeds(), name="door_casing_r"),
        frame.box([s0 - w / 2 - casing, 0, h], [s0 + w / 2 + casing, ct, h + casing], material="paint", color=color, tex_seed=seeds(), name="door_casing_top"),
    ]
    side = 1.0 if hinge_left else -1.0  # handle on the side away from the hinge
    sh, zh = s0 + side * (w / 2 - 0.08), 1.0
    lever_dir = -side  # the lever points toward the door's middle
    parts += [
        frame.ycyl(sh, t, t + 0.01, zh, 0.028, name="handle_rosette", tex_seed=seeds(), **metal),
        frame.ycyl(sh, t + 0.01, t + 0.065, zh, 0.009, name="handle_post", tex_seed=seeds(), **metal),
        frame.box([min(sh + lever_dir * 0.115, sh - lever_dir * 0.015), t + 0.065, zh - 0.01],
                  [max(sh + lever_dir * 0.115, sh - lever_dir * 0.015), t + 0.085, zh + 0.01],
                  name="handle_lever", tex_seed=seeds(), **metal),
    ]
    return parts


def _table(frame: Frame, length: float, width: float, leg: float, round_legs: bool, color, seeds: _Seeds, rng) -> list:
    top_z, thick = 0.75, 0.035
    wood = dict(material="wood", color=color)
    parts = [frame.box([-length / 2, -width / 2, top_z - thick], [length / 2, width / 2, top_z], name="table_top", tex_seed=seeds(), **wood)]
    inset = 0.06
    for i, (sx, sy) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
        cx, cy = sx * (length / 2 - inset), sy * (width / 2 - inset)
        if round_legs:
            parts.append(frame.zcyl([cx, cy], 0.0, top_z - thick, leg / 2, name=f"table_leg{i}", tex_seed=seeds(), **wood))
        else:
            parts.append(frame.box([cx - leg / 2, cy - leg / 2, 0.0], [cx + leg / 2, cy + leg / 2, top_z - thick], name=f"table_leg{i}", tex_seed=seeds(), **wood))
    # A vase and a fruit bowl-ish ball on the table.
    vx, vy = rng.uniform(-0.25, 0.25) * length, rng.uniform(-0.2, 0.2) * width
    parts.append(frame.zcyl([vx, vy], top_z, top_z + rng.uniform(0.15, 0.25), rng.uniform(0.04, 0.06), material="ceramic",
                            color=_color(rng.uniform(), 0.6, 0.8), tex_seed=seeds(), name="vase"))
    r = rng.uniform(0.035, 0.05)
    bx = vx + (0.2 if vx < 0 else -0.2)
    parts.append(Sphere(center=frame.point([bx, -vy * 0.5, top_z + r]), radius=r, material="ceramic",
                        color=_color(rng.uniform(), 0.7, 0.9), tex_seed=seeds(), name="ball"))
    return parts


def _chair(frame: Frame, color, material: str, seeds: _Seeds, idx: int) -> list:
    """A chair facing local -y: seat, four thin legs, two back posts and a rail."""
    mat = dict(material=material, color=color)
    seat_z, st, half, leg = 0.45, 0.03, 0.21, 0.03
    parts = [frame.box([-half, -half, seat_z - st / 2], [half, half, seat_z + st / 2], name=f"chair{idx}_seat", tex_seed=seeds(), **mat)]
    c = half - 0.02
    for j, (sx, sy) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)]):
        parts.append(frame.box([sx * c - leg / 2, sy * c - leg / 2, 0.0], [sx * c + leg / 2, sy * c + leg / 2, seat_z - st / 2],
                               name=f"chair{idx}_leg{j}", tex_seed=seeds(), **mat))
    top = seat_z + st / 2 + 0.42
    for j, sx in enumerate((-1, 1)):
        parts.append(frame.box([sx * c - leg / 2, c - leg / 2, seat_z + st / 2], [sx * c + leg / 2, c + leg / 2, top],
                               name=f"chair{idx}_post{j}", tex_seed=seeds(), **mat))
    parts.append(frame.box([-c + leg / 2, c - 0.012, top - 0.1], [c - leg / 2, c + 0.012, top], name=f"chair{idx}_rail", tex_seed=seeds(), **mat))
    return parts


def _sofa(frame: Frame, s0: float, length: float, color, seeds: _Seeds) -> list:
    depth, arm, back = 0.85, 0.18, 0.2
    fab = dict(material="fabric", color=color)
    a0, a1 = s0 - length / 2, s0 + length / 2
    parts = [
        frame.box([a0 + arm, 0.0, 0.0], [a1 - arm, back, 0.85], name="sofa_back", tex_seed=seeds(), **fab),
        frame.box([a0, 0.0, 0.0], [a0 + arm, depth, 0.62], name="sofa_arm_l", tex_seed=seeds(), **fab),
        frame.box([a1 - arm, 0.0, 0.0], [a1, depth, 0.62], name="sofa_arm_r", tex_seed=seeds(), **fab),
        frame.box([a0 + arm, back, 0.0], [a1 - arm, depth, 0.40], name="sofa_base", tex_seed=seeds(), **fab),
    ]
    inner0, inner1, gap = a0 + arm, a1 - arm, 0.012
    mid = (inner0 + inner1) / 2
    cushion = dict(material="fabric", color=tuple(np.clip(np.array(color) * 1.12, 0, 1)))
    parts += [
        frame.box([inner0, back, 0.40], [mid - gap / 2, depth - 0.02, 0.53], name="sofa_cushion_l", tex_seed=seeds(), **cushion),
        frame.box([mid + gap / 2, back, 0.40], [inner1, depth - 0.02, 0.53], name="sofa_cushion_r", tex_seed=seeds(), **cushion),
    ]
    return parts


def _shelf(frame: Frame, s0: float, width: float, height: float, color, seeds: _Seeds, rng) -> list:
    depth, t, back_t = 0.32, 0.02, 0.01
    wood = dict(material="wood", color=color)
    x0, x1 = s0 - width / 2, s0 + width / 2
    parts = [
        frame.box([x0, 0, 0], [x0 + t, depth, height], name="shelf_side_l", tex_seed=seeds(), **wood),
        frame.box([x1 - t, 0, 0], [x1, depth, height], name="shelf_side_r", tex_seed=seeds(), **wood),
        frame.box([x0 + t, 0, 0], [x1 - t, back_t, height], name="shelf_back", tex_seed=seeds(), **wood),
    ]
    n_levels = 4
    levels = [k * (height - t) / n_levels for k in range(n_levels + 1)]
    for k, z in enumerate(levels):
        parts.append(frame.box([x0 + t, back_t, z], [x1 - t, depth, z + t], name=f"shelf_board{k}", tex_seed=seeds(), **wood))
    n_books = 0
    for k in range(n_levels):
        z_floor, comp_h = levels[k] + t, levels[k + 1] - levels[k] - t
        cur = x0 + t + rng.uniform(0.0, 0.05)
        while True:
            kind = rng.choice(["book", "book", "book", "book", "book", "gap", "ball", "vase"])
            if kind == "book":
                bt, bh, bd = rng.uniform(0.02, 0.05), rng.uniform(0.55, 0.9) * comp_h, rng.uniform(0.16, 0.26)
                if cur + bt > x1 - t:
                    break
                col = _color(rng.uniform(), rng.uniform(0.4, 0.85), rng.uniform(0.3, 0.85))
                parts.append(frame.box([cur, depth - 0.02 - bd, z_floor], [cur + bt, depth - 0.02, z_floor + bh], material="book",
                                       color=col, tex_seed=seeds(), name=f"book{n_books}"))
                n_books += 1
                cur += bt + (0.0 if rng.uniform() < 0.6 else rng.uniform(0.001, 0.006))
            elif kind == "gap":
                cur += rng.uniform(0.03, 0.12)
            elif kind == "ball":
                r = rng.uniform(0.035, min(0.065, comp_h / 2 - 0.01))
                if cur + 2 * r > x1 - t:
                    break
                parts.append(Sphere(center=frame.point([cur + r, depth / 2, z_floor + r]), radius=r, material="ceramic",
                                    color=_color(rng.uniform(), 0.6, 0.85), tex_seed=seeds(), name=f"shelf_ball{k}"))
                cur += 2 * r + 0.01
            else:
                r, h = rng.uniform(0.03, 0.05), rng.uniform(0.08, min(0.25, comp_h - 0.03))
                if cur + 2 * r > x1 - t:
                    break
                parts.append(frame.zcyl([cur + r, depth / 2], z_floor, z_floor + h, r, material="ceramic",
                                        color=_color(rng.uniform(), 0.5, 0.8), tex_seed=seeds(), name=f"shelf_vase{k}"))
                cur += 2 * r + 0.01
    return parts


def _lamp(frame: Frame, seeds: _Seeds) -> list:
    metal = dict(material="metal", color=(0.2, 0.2, 0.22))
    return [
        frame.zcyl([0, 0], 0.0, 0.025, 0.14, name="lamp_base", tex_seed=seeds(), **metal),
        frame.zcyl([0, 0], 0.025, 1.45, 0.011, name="lamp_pole", tex_seed=seeds(), **metal),
        frame.zcyl([0, 0], 1.45, 1.75, 0.2, material="shade", color=(0.95, 0.9, 0.75), tex_seed=seeds(), name="lamp_shade"),
    ]


def _picture(frame: Frame, s: float, z: float, w: float, h: float, seeds: _Seeds, rng, idx: int) -> Box:
    frame_col = [(0.1, 0.08, 0.06), (0.85, 0.7, 0.35), (0.92, 0.92, 0.9), (0.45, 0.28, 0.15)][rng.integers(4)]
    return frame.box([s - w / 2, 0.0, z - h / 2], [s + w / 2, 0.025, z + h / 2], material="picture", color=frame_col,
                     tex_seed=seeds(), name=f"picture{idx}")


def build_room(params: SyntheticParams) -> Room:
    """Build the seeded room: exact geometry plus decor."""
    rng = np.random.default_rng([params.seed, 1])
    j = params.room_jitter
    size = np.array([params.room_length, params.room_width, params.room_height]) * (1 + rng.uniform(-j, j, 3))
    room = RoomShell(center=[0.0, 0.0, size[2] / 2], half=size / 2, material="room", name="room")
    seeds = _Seeds()
    groups: list[Group] = []

    sofa_wall, door_wall = ("N", "S") if rng.uniform() < 0.5 else ("S", "N")
    shelf_wall, lamp_wall = ("E", "W") if rng.uniform() < 0.5 else ("W", "E")

    # Door on the long wall opposite the sofa.
    dframe, dlen = _wall_frame(size, door_wall)
    door_s = rng.choice([-1, 1]) * rng.uniform(0.8, dlen / 2 - 0.75)
    door_color = [(0.93, 0.92, 0.88), (0.55, 0.36, 0.2), (0.7, 0.72, 0.74)][rng.integers(3)]
    groups.append(Group("door", _door(dframe, door_s, bool(rng.uniform() < 0.5), door_color, seeds)))

    # Sofa against its wall, away from the lamp corner.
    sframe, slen = _wall_frame(size, sofa_wall)
    lamp_side = np.sign(sframe.R[:, 0] @ _wall_frame(size, lamp_wall)[0].origin)  # toward the lamp's wall
    sofa_len = rng.uniform(1.8, 2.1)
    sofa_s = -lamp_side * rng.uniform(0.0, 0.4)
    sofa_color = _color(rng.uniform(), rng.uniform(0.25, 0.6), rng.uniform(0.35, 0.7))
    groups.append(Group("sofa", _sofa(sframe, sofa_s, sofa_len, sofa_color, seeds)))

    # Floor lamp in the corner between the sofa wall and the lamp wall.
    lframe = sframe.sub([lamp_side * (slen / 2 - 0.36), 0.36, 0.0])
    groups.append(Group("lamp", _lamp(lframe, seeds)))

    # Shelf on its short wall.
    hframe, _ = _wall_frame(size, shelf_wall)
    shelf_w = rng.uniform(0.9, 1.2)
    shelf_s = rng.uniform(-0.5, 0.5)
    groups.append(Group("shelf", _shelf(hframe, shelf_s, shelf_w, rng.uniform(1.7, 1.95), _wood(rng), seeds, rng)))

    # Table (with rug under it) and chairs, shifted from the centre away from the sofa.
    sofa_dir = -sframe.R[:, 1]  # points from the room centre toward the sofa wall
    t_center = np.array([rng.uniform(-0.3, 0.3), 0.0, 0.0]) - sofa_dir * rng.uniform(0.15, 0.3)
    t_yaw = rng.uniform(-0.12, 0.12)
    tframe = Frame(t_center, rot_z(t_yaw))
    t_len, t_wid = rng.uniform(1.3, 1.6), rng.uniform(0.75, 0.9)
    table_parts = _table(tframe, t_len, t_wid, rng.uniform(0.03, 0.04), bool(rng.uniform() < 0.5), _wood(rng), seeds, rng)
    groups.append(Group("table", table_parts))
    spots = [(-t_len / 4, -1), (t_len / 4, -1), (-t_len / 4, 1), (t_len / 4, 1), (t_len / 2, 0), (-t_len / 2, 0)]
    n_chairs = int(rng.integers(2, 5))
    chair_color = _wood(rng) if rng.uniform() < 0.6 else _color(rng.uniform(), 0.5, 0.6)
    chair_mat = "wood" if rng.uniform() < 0.6 else "paint"
    for ci, k in enumerate(rng.choice(len(spots), n_chairs, replace=False)):
        s, side = spots[k]
        if side == 0:  # at an end of the table, facing along -x or +x
            pos, yaw = [s + np.sign(s) * 0.28, 0.0, 0.0], -np.sign(s) * np.pi / 2
        else:
            pos, yaw = [s, side * (t_wid / 2 + 0.28), 0.0], 0.0 if side > 0 else np.pi
        cframe = tframe.sub(pos, yaw + rng.uniform(-0.2, 0.2))
        groups.append(Group(f"chair{ci}", _chair(cframe, chair_color, chair_mat, seeds, ci)))

    # Pictures: above the sofa, beside the door, on the lamp wall away from the lamp.
    pics = []
    n_above = int(rng.integers(1, 3))
    for k in range(n_above):
        s = sofa_s + (0.0 if n_above == 1 else (k - 0.5) * 0.8)
        pics.append(_picture(sframe, s, rng.uniform(1.45, 1.65), rng.uniform(0.45, 0.7), rng.uniform(0.35, 0.55), seeds, rng, len(pics)))
    s = -np.sign(door_s) * rng.uniform(0.3, 1.0)
    pics.append(_picture(dframe, s, rng.uniform(1.4, 1.6), rng.uniform(0.5, 0.9), rng.uniform(0.4, 0.6), seeds, rng, len(pics)))
    wframe, _ = _wall_frame(size, lamp_wall)
    pics.append(_picture(wframe, rng.uniform(-0.3, 0.3), rng.uniform(1.4, 1.6), rng.uniform(0.4, 0.8), rng.uniform(0.4, 0.7), seeds, rng, len(pics)))
    groups.append(Group("pictures", pics))

    lights = np.array([[-size[0] / 4, rng.uniform(-0.5, 0.5), size[2] - 0.3], [size[0] / 4, rng.uniform(-0.5, 0.5), size[2] - 0.3]])
    lights[:, 0] += rng.uniform(-0.3, 0.3, 2)
    decor = Decor(
        wall_color=np.array(_color(rng.uniform(0.05, 0.6), rng.uniform(0.03, 0.15), rng.uniform(0.8, 0.9))),
        ceiling_color=np.array([0.93, 0.93, 0.92]),
        floor_color=np.array(_wood(rng)),
        rug_center=t_center[:2].copy(),
        rug_half=np.array([t_len / 2 + 0.75, t_wid / 2 + 0.7]),
        rug_yaw=t_yaw,
        rug_colors=np.array([_color(rng.uniform(), rng.uniform(0.5, 0.8), rng.uniform(0.35, 0.8)) for _ in range(4)]),
        lights=lights,
        light_power=rng.uniform(0.8, 1.1, 2),
        floor_seed=int(rng.integers(1 << 30)),
    )
    geometry = SceneGeometry(room, groups)
    summary = {
        "room_size_m": np.round(size, 4).tolist(),
        "walls": {"sofa": sofa_wall, "door": door_wall, "shelf": shelf_wall, "lamp": lamp_wall},
        "n_chairs": n_chairs,
        "n_primitives": len(geometry.prims),
        "groups": [g.name for g in groups],
    }
    return Room(geometry=geometry, decor=decor, size=size, summary=summary)
