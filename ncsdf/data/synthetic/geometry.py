"""The room as a union of exact primitives: SDF, nearest ray hit and GT mesh.

Primitives are grouped per furniture item; a group's axis-aligned bounding box culls rays and
points before its primitives are tested, which keeps rendering fast in plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from ncsdf.data.synthetic.primitives import Primitive, RoomShell, max3, min3, norm3


@dataclass
class Group:
    """One furniture item: a name and the primitives that make it up."""

    name: str
    prims: list[Primitive]
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if not self.prims:
            raise ValueError(f"group {self.name!r} has no primitives")
        boxes = [p.aabb() for p in self.prims]
        self.lo = np.min([b[0] for b in boxes], axis=0) - 1e-6
        self.hi = np.max([b[1] for b in boxes], axis=0) + 1e-6


@dataclass
class Hit:
    """Nearest surface hit per ray: distance t (metres along the unit ray), world normal, primitive."""

    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    prim: np.ndarray


def _aabb_entry(o: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance at which each ray enters the box (0 if it starts inside, inf if it misses)."""
    inv = 1.0 / np.where(np.abs(d) < 1e-300, 1e-300, d)
    t1, t2 = (lo - o) * inv, (hi - o) * inv
    t_near = np.maximum(max3(np.minimum(t1, t2)), 0.0)
    t_far = min3(np.maximum(t1, t2))
    return np.where(t_near <= t_far, t_near, np.inf)


def _aabb_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return norm3(np.maximum(np.maximum(lo - p, p - hi), 0.0))


class SceneGeometry:
    """Room shell plus furniture groups; index 0 of `prims` is the room shell."""

    def __init__(self, room: RoomShell, groups: list[Group]) -> None:
        self.room = room
        self.groups = groups
        self.prims: list[Primitive] = [room] + [p for g in groups for p in g.prims]
        self._group_ids: list[np.ndarray] = []
        start = 1
        for g in groups:
            self._group_ids.append(np.arange(start, start + len(g.prims)))
            start += len(g.prims)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Signed distance in metres, positive in free space (the min of all primitive SDFs)."""
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        best = self.room.sdf(p)
        for g in self.groups:
            sel = np.nonzero(_aabb_distance(p, g.lo, g.hi) < best)[0]
            if sel.size == 0:
                continue
            sub = p[sel]
            vals = np.min([prim.sdf(sub) for prim in g.prims], axis=0)
            best[sel] = np.minimum(best[sel], vals)
        return best

    def intersect(self, o: np.ndarray, d: np.ndarray) -> Hit:
        """Nearest hit of unit rays (o, d); every ray from inside the room hits something."""
        o = np.asarray(o, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(d, dtype=np.float64).reshape(-1, 3)
        t = self.room.intersect(o, d)
        prim = np.zeros(len(o), dtype=np.int64)
        for g, ids in zip(self.groups, self._group_ids):
            sel = np.nonzero(_aabb_entry(o, d, g.lo, g.hi) < t)[0]
            if sel.size == 0:
                continue
            so, sd = o[sel], d[sel]
            for pid, p in zip(ids, g.prims):
                tp = p.intersect(so, sd)
                closer = tp < t[sel]
                if closer.any():
                    idx = sel[closer]
                    t[idx] = tp[closer]
                    prim[idx] = pid
        if not np.all(np.isfinite(t)):
            raise RuntimeError(f"{int((~np.isfinite(t)).sum())} rays left the room: a camera is outside it")
        points = o + t[:, None] * d
        normals = np.empty_like(points)
        for pid in np.unique(prim):
            m = prim == pid
            normals[m] = self.prims[pid].normal_at(points[m])
        return Hit(t=t, points=points, normals=normals, prim=prim)

    def mesh(self) -> trimesh.Trimesh:
        """Exact GT mesh in metric world coordinates, faces toward free space (parts concatenated)."""
        return trimesh.util.concatenate([p.mesh() for p in self.prims])

    def describe(self) -> list[dict]:
        """Name, type and material of every primitive, for the manifest."""
        return [
            {"name": p.name, "type": type(p).__name__, "material": p.material, "center": np.round(p.center, 4).tolist()}
            for p in self.prims
        ]
