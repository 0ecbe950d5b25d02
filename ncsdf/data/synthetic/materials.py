"""Procedural materials: albedo and Blinn-Phong specular parameters at surface points.

Albedo is a function of the hit point (world or primitive-local), so it is the same from every
view. Walls and ceiling are nearly uniform (faint low-frequency shading); floor planks, rug,
books and pictures are richly textured.
"""

from __future__ import annotations

import numpy as np

from ncsdf.data.synthetic.geometry import SceneGeometry
from ncsdf.data.synthetic.layout import Decor
from ncsdf.data.synthetic.primitives import Cylinder, Sphere
from ncsdf.data.synthetic.textures import fbm, hash01, value_noise

MATERIALS = ("room", "wood", "paint", "fabric", "book", "picture", "door", "metal", "shade", "ceramic")
# (ks, shininess) per material; the room's floor has its own (see room_albedo).
SPECULAR = {
    "room": (0.0, 1.0), "wood": (0.12, 30.0), "paint": (0.05, 20.0), "fabric": (0.0, 1.0), "book": (0.06, 25.0),
    "picture": (0.1, 60.0), "door": (0.08, 30.0), "metal": (0.6, 80.0), "shade": (0.0, 1.0), "ceramic": (0.35, 60.0),
}
FLOOR_SPECULAR = (0.15, 40.0)


class MaterialTable:
    """Per-primitive arrays (material id, colour, seed, frame, size) for vectorised shading."""

    def __init__(self, geometry: SceneGeometry, decor: Decor) -> None:
        prims = geometry.prims
        unknown = {p.material for p in prims} - set(MATERIALS)
        if unknown:
            raise ValueError(f"unknown materials {sorted(unknown)}")
        self.decor = decor
        self.mat = np.array([MATERIALS.index(p.material) for p in prims])
        self.color = np.array([p.color for p in prims], dtype=np.float64)
        self.seed = np.array([p.tex_seed for p in prims], dtype=np.int64)
        self.center = np.stack([p.center for p in prims])
        self.rot = np.stack([p.rotation for p in prims])
        half = []
        for p in prims:
            if isinstance(p, Cylinder):
                half.append([p.radius, p.radius, p.half_length])
            elif isinstance(p, Sphere):
                half.append([p.radius] * 3)
            else:  # Box and RoomShell
                half.append(list(p.half))
        self.half = np.array(half, dtype=np.float64)

    def shade_params(self, points: np.ndarray, normals: np.ndarray, prim: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Albedo (N,3), specular weight ks (N,) and shininess (N,) at surface points."""
        n = len(points)
        albedo = np.zeros((n, 3))
        ks, shin = np.zeros(n), np.ones(n)
        mat = self.mat[prim]
        for mid in np.unique(mat):
            sel = np.nonzero(mat == mid)[0]
            name = MATERIALS[mid]
            pid = prim[sel]
            p, nw = points[sel], normals[sel]
            q = np.einsum("ni,nij->nj", p - self.center[pid], self.rot[pid])
            nl = np.einsum("ni,nij->nj", nw, self.rot[pid])
            col, seed, half = self.color[pid], self.seed[pid], self.half[pid]
            ks[sel], shin[sel] = SPECULAR[name]
            if name == "room":
                albedo[sel], floor = room_albedo(p, nw, self.decor)
                ks[sel[floor]], shin[sel[floor]] = FLOOR_SPECULAR
            else:
                albedo[sel] = _ALBEDO[name](q, nl, col, seed, half)
        return np.clip(albedo, 0.0, 1.0), ks, shin


def _noise_tint(q: np.ndarray, seed: np.ndarray, scale: float, amp: float) -> np.ndarray:
    return 1.0 + amp * (2.0 * fbm(q * scale, seed) - 1.0)


def room_albedo(p: np.ndarray, n: np.ndarray, decor: Decor) -> tuple[np.ndarray, np.ndarray]:
    """Walls, ceiling, floor planks and the rug decal; returns albedo and the floor mask."""
    out = np.empty((len(p), 3))
    floor, ceil = n[:, 2] > 0.5, n[:, 2] < -0.5
    wall = ~(floor | ceil)
    out[wall] = decor.wall_color * _noise_tint(p[wall], 11, 0.6, 0.04)[:, None]
    out[ceil] = decor.ceiling_color * _noise_tint(p[ceil], 12, 0.5, 0.025)[:, None]
    fp = p[floor]
    out[floor] = _floor_planks(fp, decor)
    c, s = np.cos(decor.rug_yaw), np.sin(decor.rug_yaw)
    dxy = fp[:, :2] - decor.rug_center
    uv = np.stack([c * dxy[:, 0] + s * dxy[:, 1], -s * dxy[:, 0] + c * dxy[:, 1]], axis=1)
    on_rug = np.all(np.abs(uv) <= decor.rug_half, axis=1)
    idx = np.nonzero(floor)[0][on_rug]
    out[idx] = _rug(uv[on_rug], fp[on_rug], decor)
    floor_only = floor.copy()
    floor_only[idx] = False
    return out, floor_only


def _floor_planks(p: np.ndarray, decor: Decor) -> np.ndarray:
    x, y = p[:, 0], p[:, 1]
    width, length, seed = 0.16, 1.3, decor.floor_seed
    row_f = y / width
    row = np.floor(row_f)
    v = row_f - row
    xo = x + hash01(row, seed) * length
    col_f = xo / length
    col = np.floor(col_f)
    u = col_f - col
    tone = 0.78 + 0.4 * hash01(row, col, seed + 1)
    warp = fbm(np.stack([x * 1.5, y * 6.0, row * 3.1], axis=1), seed + 2)
    grain = np.sin(2 * np.pi * (v * 4.0 + 3.0 * warp))
    alb = decor.floor_color * (tone * (0.86 + 0.14 * grain))[:, None]
    gap = (np.minimum(v, 1 - v) * width < 0.003) | (np.minimum(u, 1 - u) * length < 0.003)
    alb[gap] *= 0.4
    return alb


def _rug(uv: np.ndarray, p: np.ndarray, decor: Decor) -> np.ndarray:
    a, b, c, d = decor.rug_colors
    u, v = uv[:, 0], uv[:, 1]
    edge = np.min(decor.rug_half - np.abs(uv), axis=1)
    k = 0.28
    checker = (np.floor(u / k + v / k) + np.floor(u / k - v / k)) % 2 == 0
    out = np.where(checker[:, None], c, d)
    rel = (u / decor.rug_half[0]) ** 2 + (v / decor.rug_half[1]) ** 2
    out = np.where((rel < 0.12)[:, None], b, out)
    out = np.where(((rel > 0.12) & (rel < 0.16))[:, None], a, out)
    out = np.where((edge < 0.16)[:, None], a, out)
    out = np.where(((edge > 0.1) & (edge < 0.13))[:, None], b, out)
    fibre = 0.85 + 0.3 * value_noise(p * 45.0, 5)
    return out * fibre[:, None]


def _long_axis_coords(q: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    long = np.argmax(half, axis=1)
    rows = np.arange(len(q))
    along = q[rows, long]
    across = q.sum(axis=1) - along
    return along, across


def _wood(q, nl, col, seed, half):
    along, across = _long_axis_coords(q, half)
    warp = fbm(np.stack([along * 2.0, across * 10.0, seed * 1.7], axis=1), seed)
    grain = np.sin(2 * np.pi * (across * 45.0 + 2.5 * warp))
    return col * ((0.84 + 0.16 * grain) * _noise_tint(q, seed, 3.0, 0.08))[:, None]


def _paint(q, nl, col, seed, half):
    return col * _noise_tint(q, seed, 2.0, 0.03)[:, None]


def _fabric(q, nl, col, seed, half):
    return col * (0.86 + 0.14 * fbm(q * 25.0, seed))[:, None]


def _book(q, nl, col, seed, half):
    """Books stand with local z up and the spine on local +y; tops and fore-edges show pages."""
    hz = q[:, 2] / half[:, 2]
    spine = nl[:, 1] > 0.5
    pages = (np.abs(nl[:, 2]) > 0.5) | (nl[:, 1] < -0.5)
    out = col.copy()
    band = spine & (np.abs(hz) > 0.7) & (np.abs(hz) < 0.78)
    out[band] = (0.85, 0.7, 0.3)
    label = spine & (np.abs(hz) < 0.3) & (np.abs(q[:, 0]) < 0.6 * half[:, 0])
    light = col * 0.3 + 0.7 * np.array([0.95, 0.93, 0.85])
    out[label] = light[label] * (0.75 + 0.25 * (np.sin(q[label, 2] * 180.0 + seed[label]) > 0))[:, None]
    out[pages] = np.array([0.93, 0.9, 0.8]) * (0.92 + 0.08 * np.sin(q[pages, 0] * 900.0))[:, None]
    return out


def _picture(q, nl, col, seed, half):
    """A frame in the primitive's colour around colourful abstract content on the front (+y) face."""
    fw, mat = 0.045, 0.02
    hx, hz = half[:, 0], half[:, 2]
    front = nl[:, 1] > 0.5
    inner = front & (np.abs(q[:, 0]) < hx - fw) & (np.abs(q[:, 2]) < hz - fw)
    canvas = inner & (np.abs(q[:, 0]) < hx - fw - mat) & (np.abs(q[:, 2]) < hz - fw - mat)
    out = col * _noise_tint(q, seed, 8.0, 0.1)[:, None]
    out[inner] = (0.94, 0.93, 0.9)
    if canvas.any():
        s = seed[canvas]
        a = q[canvas, 0] / (hx[canvas] - fw - mat)
        b = q[canvas, 2] / (hz[canvas] - fw - mat)
        c0 = np.stack([hash01(s, 0, k) for k in range(3)], axis=1)
        c1 = np.stack([hash01(s, 1, k) for k in range(3)], axis=1)
        img = c0 * (0.5 + 0.5 * b)[:, None] + c1 * (0.5 - 0.5 * b)[:, None]
        for blob in range(6):
            bx, by = 2 * hash01(s, blob, 10) - 1, 2 * hash01(s, blob, 11) - 1
            r = 0.15 + 0.4 * hash01(s, blob, 12)
            w = np.exp(-((a - bx) ** 2 + (b - by) ** 2) / (r * r))
            bc = np.stack([hash01(s, blob, 20 + k) for k in range(3)], axis=1)
            img = img * (1 - w[:, None]) + bc * w[:, None]
        stripes = np.sin(8.0 * a + 5.0 * b + 6.0 * hash01(s, 30)) > 0.8
        img[stripes] *= 0.3
        out[canvas] = img
    return out


def _door(q, nl, col, seed, half):
    """Painted door leaf with two recessed panels outlined by grooves on both faces."""
    out = col * _noise_tint(q, seed, 2.0, 0.03)[:, None]
    x, z = q[:, 0], q[:, 2]
    face = np.abs(nl[:, 1]) > 0.5
    for z0, z1 in ((0.05, 0.85), (-0.85, -0.1)):
        dx = np.abs(np.abs(x) - 0.3)
        inside_x = np.abs(x) <= 0.3 + 0.012
        inside_z = (z >= z0 - 0.012) & (z <= z1 + 0.012)
        groove = face & (((dx < 0.012) & inside_z) | (inside_x & ((np.abs(z - z0) < 0.012) | (np.abs(z - z1) < 0.012))))
        out[groove] *= 0.72
    return out


def _metal(q, nl, col, seed, half):
    return col * _noise_tint(q, seed, 20.0, 0.05)[:, None]


def _shade(q, nl, col, seed, half):
    return col * _noise_tint(q, seed, 15.0, 0.05)[:, None]


def _ceramic(q, nl, col, seed, half):
    return col * _noise_tint(q, seed, 6.0, 0.04)[:, None]


_ALBEDO = {
    "wood": _wood, "paint": _paint, "fabric": _fabric, "book": _book, "picture": _picture, "door": _door,
    "metal": _metal, "shade": _shade, "ceramic": _ceramic,
}
