"""A tiny analytic scene for tests and smoke runs: a box-shaped room with one box inside.

Rendered by sphere tracing its exact SDF; the priors are the exact normals. Metric world, origin at
the room centre; the normalized frame scales the room into [-1, 1]^3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ncsdf.data.scene import Scene


@dataclass(frozen=True)
class AnalyticRoom:
    """Room half-extents and one box (centre, half-extents), metres."""

    room_half: tuple[float, float, float] = (2.0, 1.5, 1.25)
    box_center: tuple[float, float, float] = (0.6, 0.3, -0.85)
    box_half: tuple[float, float, float] = (0.45, 0.35, 0.4)

    def sdf(self, p: np.ndarray) -> np.ndarray:
        """Exact SDF, positive in the free space inside the room (z is up, floor at -room_half[2])."""
        room = np.min(np.asarray(self.room_half) - np.abs(p), axis=-1)
        q = np.abs(p - np.asarray(self.box_center)) - np.asarray(self.box_half)
        box = np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)
        return np.minimum(room, box)

    def normal(self, p: np.ndarray, eps: float = 1e-5) -> np.ndarray:
        """Unit SDF gradient by central differences (exact on faces, away from edges)."""
        offsets = np.eye(3) * eps
        g = np.stack([self.sdf(p + o) - self.sdf(p - o) for o in offsets], axis=-1)
        return g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-12)

    def albedo(self, p: np.ndarray) -> np.ndarray:
        """Procedural texture: checkered floor, striped walls, a checkered box; enough for colour cues."""
        h = np.asarray(self.room_half)
        checker = ((np.floor(p[..., 0] * 2.5) + np.floor(p[..., 1] * 2.5)) % 2)[..., None]
        floor = 0.35 + 0.3 * checker * np.array([0.9, 0.6, 0.3])
        stripes = (0.5 + 0.5 * np.sin(p[..., :1] * 7.0 + p[..., 1:2] * 5.0 + p[..., 2:3] * 3.0))
        walls = 0.55 + 0.25 * stripes * np.array([0.3, 0.5, 0.9])
        bc = np.asarray(self.box_center)
        box_check = ((np.floor((p[..., 0] - bc[0]) * 8) + np.floor((p[..., 1] - bc[1]) * 8) + np.floor((p[..., 2] - bc[2]) * 8)) % 2)[..., None]
        box = 0.2 + 0.6 * box_check * np.array([0.9, 0.2, 0.2])
        q = np.abs(p - bc) - np.asarray(self.box_half)
        on_box = (q.max(axis=-1) < 1e-3)[..., None]
        on_floor = (p[..., 2:3] < -h[2] + 1e-3)
        return np.where(on_box, box, np.where(on_floor, floor, walls))

    def mesh(self, max_edge: float = 0.04) -> trimesh.Trimesh:
        """Exact GT mesh: the room shell with faces inward (toward free space) plus the box, subdivided
        to edges of at most `max_edge` metres so that its vertices sample its surface (the `vertices`
        point set of the evaluation refuses coarser meshes)."""
        shell = trimesh.creation.box(extents=2 * np.asarray(self.room_half))
        shell.invert()
        box = trimesh.creation.box(extents=2 * np.asarray(self.box_half))
        box.apply_translation(self.box_center)
        mesh = trimesh.util.concatenate([shell, box])
        vertices, faces = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=max_edge, max_iter=20)
        return trimesh.Trimesh(vertices, faces, process=False)


def orbit_cameras(num_views: int, radius: float, height: float, seed: int) -> np.ndarray:
    """Metric c2w (OpenCV axes) on a jittered circle, each looking outward-ish at the walls."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(num_views):
        a = 2 * np.pi * i / num_views
        center = np.array([radius * np.cos(a), radius * np.sin(a), height + rng.uniform(-0.1, 0.1)])
        yaw = a + np.pi * 0.6 + rng.uniform(-0.3, 0.3)
        forward = np.array([np.cos(yaw), np.sin(yaw), rng.uniform(-0.45, -0.15)])
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        c2w = np.eye(4)
        c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = right, down, forward, center
        out.append(c2w)
    return np.stack(out)


def sphere_trace(room: AnalyticRoom, origins: np.ndarray, dirs: np.ndarray, iters: int = 96) -> np.ndarray:
    """Ray distance to the first zero crossing of the SDF, vectorised over all rays."""
    t = np.zeros(origins.shape[0])
    for _ in range(iters):
        d = room.sdf(origins + t[:, None] * dirs)
        t = t + d
    return t


def render_analytic_scene(room: AnalyticRoom, num_views: int, width: int, height: int, seed: int) -> Scene:
    """Images, exact camera-frame normals (the priors and the GT), GT z-depth, a monocular-like depth prior
    (the GT z-depth under a per-image scale and shift, as the affine ambiguity of real ones), cameras."""
    fx = fy = 0.8 * width
    K = np.array([[fx, 0, (width - 1) / 2], [0, fy, (height - 1) / 2], [0, 0, 1.0]])
    c2w_world = orbit_cameras(num_views, radius=0.9, height=-0.1, seed=seed)
    v, u = np.meshgrid(np.arange(height, dtype=np.float64), np.arange(width, dtype=np.float64), indexing="ij")
    d_cam = np.stack([(u - K[0, 2]) / fx, (v - K[1, 2]) / fy, np.ones_like(u)], -1).reshape(-1, 3)
    d_cam /= np.linalg.norm(d_cam, axis=-1, keepdims=True)
    light = np.array([0.3, 0.2, 0.93])
    light /= np.linalg.norm(light)
    images, normals, depths = [], [], []
    for c2w in c2w_world:
        dirs = d_cam @ c2w[:3, :3].T
        origins = np.broadcast_to(c2w[:3, 3], dirs.shape)
        t = sphere_trace(room, origins, dirs)
        hit = origins + t[:, None] * dirs
        n_world = room.normal(hit)
        shade = 0.45 + 0.55 * np.abs(n_world @ light)
        rgb = np.clip(room.albedo(hit) * shade[:, None], 0.0, 1.0)
        images.append(rgb.reshape(height, width, 3))
        normals.append((n_world @ c2w[:3, :3]).reshape(height, width, 3))
        depths.append((t * d_cam[:, 2]).reshape(height, width))  # ray length -> distance along the axis
    scale = 1.05 * max(room.room_half)
    scale_mat = np.diag([scale, scale, scale, 1.0])
    c2w_norm = c2w_world.copy()
    c2w_norm[:, :3, 3] /= scale
    normals = np.stack(normals).astype(np.float32)
    gt_depths = np.stack(depths).astype(np.float32)
    affine = np.random.default_rng(seed + 7919).uniform([0.5, 0.1], [2.0, 0.5], size=(num_views, 2))
    mono_depths = (affine[:, :1, None] * gt_depths + affine[:, 1:, None]).astype(np.float32)
    return Scene(
        name="analytic_room",
        images=np.stack(images).astype(np.float32),
        normals=normals,
        K=np.repeat(K[None], num_views, axis=0).astype(np.float32),
        c2w=c2w_norm.astype(np.float32),
        scale_mat=scale_mat,
        gt_normals=normals,
        depths=mono_depths,
        gt_depths=gt_depths,
    )
