"""Depth maps of a triangle mesh from a vectorised z-buffer rasteriser in torch (evaluation only).

OpenCV pinhole cameras with the project convention: pixel (u, v) has its centre at (u, v), so the
ray through it is ((u - cx)/fx, (v - cy)/fy, 1). Depth is camera z (not ray length); 0 = no surface.
Triangles are clipped against the near plane (as a GL pipeline does) and may be back-face culled
(a face is front-facing when its right-hand-rule normal points towards the camera).
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh


def _clip_near(tri: torch.Tensor, near: float) -> torch.Tensor:
    """Clip camera-space triangles (T,3,3) against z >= near; returns the surviving/split triangles.

    Winding is preserved: one vertex behind gives a quad (two triangles), two behind a triangle.
    """
    behind = tri[..., 2] < near
    nb = behind.sum(1)
    keep = [tri[nb == 0]]

    def roll(t: torch.Tensor, first: torch.Tensor) -> torch.Tensor:
        order = (first[:, None] + torch.arange(3, device=t.device)[None]) % 3
        return torch.gather(t, 1, order[..., None].expand(-1, -1, 3))

    def cut(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        s = ((near - a[:, 2]) / (b[:, 2] - a[:, 2]))[:, None]
        p = a + s * (b - a)
        p[:, 2] = near
        return p

    one = nb == 1
    if one.any():
        t = roll(tri[one], behind[one].to(torch.int64).argmax(1))  # A behind, B and C in front
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        p, q = cut(a, b), cut(a, c)
        keep += [torch.stack([p, b, c], 1), torch.stack([p, c, q], 1)]
    two = nb == 2
    if two.any():
        t = roll(tri[two], (~behind[two]).to(torch.int64).argmax(1))  # A in front, B and C behind
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        keep.append(torch.stack([a, cut(a, b), cut(a, c)], 1))
    return torch.cat(keep, 0)


class DepthRasterizer:
    """Holds one mesh on a torch device and renders its depth for any pinhole camera."""

    def __init__(self, mesh: trimesh.Trimesh, device: str = "cpu", chunk: int = 1 << 22) -> None:
        self.device = torch.device(device)
        self.vertices = torch.as_tensor(np.asarray(mesh.vertices, dtype=np.float64), device=self.device)
        self.faces = torch.as_tensor(np.asarray(mesh.faces, dtype=np.int64), device=self.device)
        self.chunk = int(chunk)

    @torch.no_grad()
    def depth(self, K: np.ndarray, c2w: np.ndarray, width: int, height: int, near: float = 0.05,
              cull_backfaces: bool = True) -> np.ndarray:
        """Depth image (height, width) float32 of the nearest surface along each pixel's ray.

        Vertices are projected once each; faces wholly in front of the near plane take their corners'
        projections, only the few that cross it are clipped, and faces whose pixel box misses the image are
        dropped before any edge function is computed (most of a room's faces, from any one camera)."""
        dev = self.device
        c2w_t = torch.as_tensor(np.asarray(c2w, dtype=np.float64), device=dev)
        R, t = c2w_t[:3, :3], c2w_t[:3, 3]
        vc = (self.vertices - t) @ R  # world -> camera: R^T (x - t)
        faces = self.faces
        if cull_backfaces:
            tri = vc[faces]
            n = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            faces = faces[(n * tri[:, 0]).sum(1) < 0]
        fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])

        def project(p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            """Camera-space points (..., 3) -> pixel x, pixel y and depth z."""
            return fx * p[..., 0] / p[..., 2] + cx, fy * p[..., 1] / p[..., 2] + cy, p[..., 2]

        in_front = (vc[:, 2] >= near)[faces]  # (F, 3)
        whole = in_front.all(1)
        xv, yv, zv = project(vc)  # behind-the-camera vertices give garbage here, used by no whole face
        kept = faces[whole]
        x, y, z = xv[kept], yv[kept], zv[kept]  # (T, 3) each
        crossing = in_front.any(1) & ~whole
        if crossing.any():
            clip_x, clip_y, clip_z = project(_clip_near(vc[faces[crossing]], near))
            x, y, z = torch.cat([x, clip_x]), torch.cat([y, clip_y]), torch.cat([z, clip_z])
        u0 = torch.ceil(x.min(1).values).clamp(min=0)
        u1 = torch.floor(x.max(1).values).clamp(max=width - 1)
        v0 = torch.ceil(y.min(1).values).clamp(min=0)
        v1 = torch.floor(y.max(1).values).clamp(max=height - 1)
        on_image = ((u1 >= u0) & (v1 >= v0)).nonzero().squeeze(1)
        x, y, z = x[on_image], y[on_image], z[on_image]
        u0, u1, v0, v1 = u0[on_image], u1[on_image], v0[on_image], v1[on_image]
        # Edge functions e_i(p) for edge (j, k) opposite vertex i, in coordinates local to (u0, v0).
        xl, yl = x - u0[:, None], y - v0[:, None]
        j, k = [1, 2, 0], [2, 0, 1]
        ea = -(yl[:, k] - yl[:, j])  # coefficient of dx
        eb = xl[:, k] - xl[:, j]  # coefficient of dy
        ec = (yl[:, k] - yl[:, j]) * xl[:, j] - (xl[:, k] - xl[:, j]) * yl[:, j]
        area = ec.sum(1)  # = e_0 + e_1 + e_2 at any point: twice the signed area
        sel = (area.abs() > 1e-12).nonzero().squeeze(1)
        inv_area = 1.0 / area[sel, None]
        ea, eb, ec = ea[sel] * inv_area, eb[sel] * inv_area, ec[sel] * inv_area  # barycentrics
        iz = 1.0 / z[sel]
        pa, pb, pc = (ea * iz).sum(1), (eb * iz).sum(1), (ec * iz).sum(1)  # 1/z is linear on screen
        coef = torch.cat([ea, eb, ec, pa[:, None], pb[:, None], pc[:, None]], 1).to(torch.float32)
        u0, v0 = u0[sel].long(), v0[sel].long()
        bw = (u1[sel].long() - u0 + 1)
        counts = bw * (v1[sel].long() - v0 + 1)
        zbuf = torch.full((height * width,), float("inf"), dtype=torch.float32, device=dev)
        ends = torch.cumsum(counts, 0)
        start = 0
        while start < len(counts):
            base = int(ends[start - 1]) if start > 0 else 0
            stop = int(torch.searchsorted(ends, base + self.chunk, right=True))
            stop = max(stop, start + 1)
            self._raster_chunk(zbuf, coef[start:stop], u0[start:stop], v0[start:stop], bw[start:stop],
                               counts[start:stop], width)
            start = stop
        zbuf[torch.isinf(zbuf)] = 0.0
        return zbuf.view(height, width).cpu().numpy()

    @staticmethod
    def _raster_chunk(zbuf, coef, u0, v0, bw, counts, width) -> None:
        dev = coef.device
        tid = torch.repeat_interleave(torch.arange(len(counts), device=dev), counts)
        offs = torch.cumsum(counts, 0) - counts
        local = torch.arange(int(counts.sum()), device=dev) - offs[tid]
        w = bw[tid]
        dy = torch.div(local, w, rounding_mode="floor")
        dx = local - dy * w
        c = coef[tid]
        fx, fy = dx.to(torch.float32)[:, None], dy.to(torch.float32)[:, None]
        bary = c[:, 0:3] * fx + c[:, 3:6] * fy + c[:, 6:9]
        inside = (bary >= -1e-6).all(1)
        invz = c[:, 9] * fx[:, 0] + c[:, 10] * fy[:, 0] + c[:, 11]
        inside &= invz > 0
        pix = (v0[tid] + dy) * width + (u0[tid] + dx)
        zbuf.scatter_reduce_(0, pix[inside], 1.0 / invz[inside], reduce="amin")


def rasterize_depth(mesh: trimesh.Trimesh, K: np.ndarray, c2w: np.ndarray, width: int, height: int,
                 near: float = 0.05, cull_backfaces: bool = True, device: str = "cpu") -> np.ndarray:
    """One-off depth render of `mesh` (see DepthRasterizer.depth)."""
    return DepthRasterizer(mesh, device).depth(K, c2w, width, height, near, cull_backfaces)
