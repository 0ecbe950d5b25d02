"""Exact primitives of the synthetic room: signed distance, ray intersection, surface normal, mesh.

Every primitive is solid (negative inside) except `RoomShell`, whose solid is everything *outside*
the room box, so its SDF is positive inside the room. All methods are vectorised over points or
rays given as (N, 3) float64 arrays in metric world coordinates. Ray directions must be unit
vectors; returned ray parameters are then distances in metres (np.inf where the ray misses).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
import trimesh

_EPS_T = 1e-9  # hits closer than this to the ray origin are ignored (origins lie in free space)


def rot_z(angle: float) -> np.ndarray:
    """Rotation about the world up axis (z) by `angle` radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def frame_from_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector `axis` (for cylinders along any axis)."""
    z = np.asarray(axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


@dataclass
class Primitive(ABC):
    """Common placement and material data: local coords q = R^T (p - center)."""

    center: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    material: str = "paint"
    color: tuple[float, float, float] = (0.7, 0.7, 0.7)
    tex_seed: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        self.center = np.asarray(self.center, dtype=np.float64)
        self.rotation = np.asarray(self.rotation, dtype=np.float64)

    def to_local(self, p: np.ndarray) -> np.ndarray:
        return (p - self.center) @ self.rotation

    def dir_to_local(self, d: np.ndarray) -> np.ndarray:
        return d @ self.rotation

    def dir_to_world(self, n_local: np.ndarray) -> np.ndarray:
        return n_local @ self.rotation.T

    # Interface implemented by subclasses.
    @abstractmethod
    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Exact signed distance (positive outside the solid)."""

    @abstractmethod
    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Ray distance to the first hit (inf for a miss)."""

    @abstractmethod
    def normal_at(self, p: np.ndarray) -> np.ndarray:
        """Outward unit normal at surface points."""

    @abstractmethod
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World-space bounding box (min, max)."""

    @abstractmethod
    def mesh(self) -> trimesh.Trimesh:
        """Exact triangle mesh in world coordinates."""


def max3(a: np.ndarray) -> np.ndarray:
    """Row-wise max of an (N, 3) array (much faster than a reduction over a length-3 axis)."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def min3(a: np.ndarray) -> np.ndarray:
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def norm3(a: np.ndarray) -> np.ndarray:
    return np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1] + a[:, 2] * a[:, 2])


def _safe_inverse(d: np.ndarray) -> np.ndarray:
    """1/d with zero components replaced by a huge value of positive sign (slab-test safe)."""
    dd = np.where(np.abs(d) < 1e-300, 1e-300, d)
    return 1.0 / dd


def _box_sdf_local(q: np.ndarray, half: np.ndarray) -> np.ndarray:
    dq = np.abs(q) - half
    return norm3(np.maximum(dq, 0.0)) + np.minimum(max3(dq), 0.0)


def _box_corners(center: np.ndarray, rotation: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return center + (signs * half) @ rotation.T


@dataclass
class Box(Primitive):
    """Oriented box with half extents `half` along its local axes."""

    half: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))

    def __post_init__(self) -> None:
        super().__post_init__()
        self.half = np.asarray(self.half, dtype=np.float64)
        if np.any(self.half <= 0):
            raise ValueError(f"box {self.name!r}: half extents must be positive, got {self.half}")

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return _box_sdf_local(self.to_local(p), self.half)

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ol, inv = self.to_local(o), _safe_inverse(self.dir_to_local(d))
        t1 = (-self.half - ol) * inv
        t2 = (self.half - ol) * inv
        t_near = max3(np.minimum(t1, t2))
        t_far = min3(np.maximum(t1, t2))
        hit = (t_near <= t_far) & (t_near > _EPS_T)
        return np.where(hit, t_near, np.inf)

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        q = self.to_local(p)
        axis = np.argmax(np.abs(q) - self.half, axis=-1)
        n = np.zeros_like(q)
        rows = np.arange(len(q))
        n[rows, axis] = np.sign(q[rows, axis])
        return self.dir_to_world(n)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c = _box_corners(self.center, self.rotation, self.half)
        return c.min(axis=0), c.max(axis=0)

    def mesh(self) -> trimesh.Trimesh:
        tf = np.eye(4)
        tf[:3, :3] = self.rotation
        tf[:3, 3] = self.center
        return trimesh.creation.box(extents=2.0 * self.half, transform=tf)


@dataclass
class Cylinder(Primitive):
    """Capped cylinder of `radius` along its local z axis, from -half_length to +half_length."""

    radius: float = 0.1
    half_length: float = 0.5
    sections: int = 48

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.radius <= 0 or self.half_length <= 0:
            raise ValueError(f"cylinder {self.name!r}: radius and half_length must be positive")

    def sdf(self, p: np.ndarray) -> np.ndarray:
        q = self.to_local(p)
        dr = np.hypot(q[:, 0], q[:, 1]) - self.radius
        dz = np.abs(q[:, 2]) - self.half_length
        return np.minimum(np.maximum(dr, dz), 0.0) + np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ol, dl = self.to_local(o), self.dir_to_local(d)
        r, hl = self.radius, self.half_length
        a = dl[:, 0] ** 2 + dl[:, 1] ** 2
        b = 2.0 * (ol[:, 0] * dl[:, 0] + ol[:, 1] * dl[:, 1])
        c = ol[:, 0] ** 2 + ol[:, 1] ** 2 - r * r
        disc = b * b - 4.0 * a * c
        ok = (disc >= 0) & (a > 1e-18)
        with np.errstate(invalid="ignore", divide="ignore"):
            t_side = (-b - np.sqrt(np.where(ok, disc, 0.0))) / np.where(ok, 2.0 * a, 1.0)
        z_side = ol[:, 2] + t_side * dl[:, 2]
        t_side = np.where(ok & (t_side > _EPS_T) & (np.abs(z_side) <= hl), t_side, np.inf)
        inv = _safe_inverse(dl[:, 2])
        best = t_side
        with np.errstate(over="ignore", invalid="ignore"):  # rays parallel to the caps give inf, discarded
            for cap in (-hl, hl):
                t = (cap - ol[:, 2]) * inv
                x = ol[:, 0] + t * dl[:, 0]
                y = ol[:, 1] + t * dl[:, 1]
                t = np.where((t > _EPS_T) & (x * x + y * y <= r * r), t, np.inf)
                best = np.minimum(best, t)
        return best

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        q = self.to_local(p)
        rho = np.hypot(q[:, 0], q[:, 1])
        on_cap = np.abs(np.abs(q[:, 2]) - self.half_length) < np.abs(rho - self.radius)
        n = np.zeros_like(q)
        safe = np.maximum(rho, 1e-12)
        n[:, 0] = np.where(on_cap, 0.0, q[:, 0] / safe)
        n[:, 1] = np.where(on_cap, 0.0, q[:, 1] / safe)
        n[:, 2] = np.where(on_cap, np.sign(q[:, 2]), 0.0)
        return self.dir_to_world(n)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c = _box_corners(self.center, self.rotation, np.array([self.radius, self.radius, self.half_length]))
        return c.min(axis=0), c.max(axis=0)

    def mesh(self) -> trimesh.Trimesh:
        tf = np.eye(4)
        tf[:3, :3] = self.rotation
        tf[:3, 3] = self.center
        return trimesh.creation.cylinder(
            radius=self.radius, height=2.0 * self.half_length, sections=self.sections, transform=tf
        )


@dataclass
class Sphere(Primitive):
    """Solid sphere."""

    radius: float = 0.1

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.radius <= 0:
            raise ValueError(f"sphere {self.name!r}: radius must be positive")

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return norm3(p - self.center) - self.radius

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        oc = o - self.center
        b = np.einsum("ij,ij->i", oc, d)
        c = np.einsum("ij,ij->i", oc, oc) - self.radius**2
        disc = b * b - c
        t = -b - np.sqrt(np.maximum(disc, 0.0))
        return np.where((disc >= 0) & (t > _EPS_T), t, np.inf)

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        v = p - self.center
        return v / np.linalg.norm(v, axis=-1, keepdims=True)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.radius, self.center + self.radius

    def mesh(self) -> trimesh.Trimesh:
        m = trimesh.creation.icosphere(subdivisions=3, radius=self.radius)
        m.apply_translation(self.center)
        return m


@dataclass
class RoomShell(Primitive):
    """The room's floor, walls and ceiling: the inside of an axis-aligned box, seen from inside."""

    half: np.ndarray = field(default_factory=lambda: np.ones(3))

    def __post_init__(self) -> None:
        super().__post_init__()
        self.half = np.asarray(self.half, dtype=np.float64)
        if not np.allclose(self.rotation, np.eye(3)):
            raise ValueError("the room shell is axis-aligned; rotation must be the identity")

    def sdf(self, p: np.ndarray) -> np.ndarray:
        return -_box_sdf_local(p - self.center, self.half)

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        ol = o - self.center
        inv = _safe_inverse(d)
        t_exit = min3(np.maximum((-self.half - ol) * inv, (self.half - ol) * inv))
        return np.where(t_exit > _EPS_T, t_exit, np.inf)

    def normal_at(self, p: np.ndarray) -> np.ndarray:
        q = p - self.center
        axis = np.argmin(self.half - np.abs(q), axis=-1)
        n = np.zeros_like(q)
        rows = np.arange(len(q))
        n[rows, axis] = -np.sign(q[rows, axis])
        return n

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.center - self.half, self.center + self.half

    def mesh(self) -> trimesh.Trimesh:
        tf = np.eye(4)
        tf[:3, 3] = self.center
        box = trimesh.creation.box(extents=2.0 * self.half, transform=tf)
        # Reversed winding: faces toward the inside of the room (free space).
        return trimesh.Trimesh(vertices=box.vertices, faces=box.faces[:, ::-1], process=False)
