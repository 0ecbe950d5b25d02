"""Sparse TSDF fusion of depth images (torch) and mesh extraction (scikit-image marching cubes).

Mirrors Open3D's legacy `ScalableTSDFVolume` as the MonoSDF/ManhattanSDF evaluation uses it:
voxel centres at (i + 0.5) * voxel_length on a world-anchored lattice, 16^3-voxel blocks allocated
where a depth point's +-sdf_trunc box reaches, each frame integrating every voxel of the blocks its
depth touches; a voxel projects to its nearest pixel, the SDF is measured along the pixel's ray,
updates only where sdf > -sdf_trunc, tsdf = min(1, sdf / sdf_trunc), weight +1 (running mean);
depths of 0 or beyond depth_trunc are ignored; cubes with any unobserved corner are not meshed.
"""

from __future__ import annotations

import numpy as np
import torch
import trimesh
from skimage.measure import marching_cubes


class TSDFVolume:
    """A block-sparse TSDF over a bounded world box (every depth point must come from inside it)."""

    def __init__(self, bounds: np.ndarray, voxel_length: float = 0.01, sdf_trunc: float = 0.03,
                 depth_trunc: float = 5.0, block_resolution: int = 16, device: str = "cpu") -> None:
        self.voxel = float(voxel_length)
        self.trunc = float(sdf_trunc)
        self.depth_trunc = float(depth_trunc)
        self.res = int(block_resolution)
        self.block = self.voxel * self.res
        self.device = torch.device(device)
        bounds = np.asarray(bounds, dtype=np.float64).reshape(2, 3)
        lo = np.floor((bounds[0] - self.trunc) / self.block).astype(np.int64) - 1
        hi = np.floor((bounds[1] + self.trunc) / self.block).astype(np.int64) + 1
        self.block_lo = lo  # world block index of grid cell 0
        self.grid_dims = hi - lo + 1
        self.slot = torch.full(tuple(self.grid_dims.tolist()), -1, dtype=torch.int64, device=self.device)
        self.block_ids = torch.zeros((0, 3), dtype=torch.int64, device=self.device)  # grid coords per slot
        n3 = self.res ** 3
        self.tsdf = torch.zeros((0, n3), dtype=torch.float32, device=self.device)
        self.weight = torch.zeros((0, n3), dtype=torch.float32, device=self.device)
        r = torch.arange(self.res, device=self.device)
        self._local = torch.stack(torch.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)  # (n3, 3)

    @property
    def num_blocks(self) -> int:
        return int(self.block_ids.shape[0])

    def _allocate(self, cells: torch.Tensor) -> torch.Tensor:
        """Slots of the given grid cells (C, 3), allocating blocks that do not exist yet."""
        slots = self.slot[cells[:, 0], cells[:, 1], cells[:, 2]]
        new = cells[slots < 0]
        if len(new):
            ids = torch.arange(self.num_blocks, self.num_blocks + len(new), device=self.device)
            self.slot[new[:, 0], new[:, 1], new[:, 2]] = ids
            self.block_ids = torch.cat([self.block_ids, new], 0)
            n3 = self.res ** 3
            self.tsdf = torch.cat([self.tsdf, torch.zeros((len(new), n3), device=self.device)], 0)
            self.weight = torch.cat([self.weight, torch.zeros((len(new), n3), device=self.device)], 0)
            slots = self.slot[cells[:, 0], cells[:, 1], cells[:, 2]]
        return slots

    @torch.no_grad()
    def integrate(self, depth: np.ndarray, K: np.ndarray, c2w: np.ndarray) -> None:
        """Fuse one depth image (H, W) (camera z, metres; 0 = none) seen from c2w with intrinsics K."""
        dev = self.device
        d = torch.as_tensor(np.asarray(depth, dtype=np.float32), device=dev)
        d = torch.where(d > self.depth_trunc, torch.zeros_like(d), d)
        h, w = d.shape
        fx, fy, cx, cy = float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
        pose = torch.as_tensor(np.asarray(c2w, dtype=np.float64), device=dev)
        R, t = pose[:3, :3], pose[:3, 3]
        v, u = torch.nonzero(d > 0, as_tuple=True)
        if len(v) == 0:
            return
        z = d[v, u].double()
        pc = torch.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], 1)
        pw = pc @ R.T + t
        lo_c = torch.floor((pw - self.trunc) / self.block).long() - torch.as_tensor(self.block_lo, device=dev)
        hi_c = torch.floor((pw + self.trunc) / self.block).long() - torch.as_tensor(self.block_lo, device=dev)
        dims = torch.as_tensor(self.grid_dims, device=dev)
        touched = torch.zeros(tuple(self.grid_dims.tolist()), dtype=torch.bool, device=dev)
        span = int((hi_c - lo_c).max())
        for ox in range(span + 1):
            for oy in range(span + 1):
                for oz in range(span + 1):
                    c = lo_c + torch.as_tensor([ox, oy, oz], device=dev)
                    c = torch.minimum(c, hi_c)
                    good = ((c >= 0) & (c < dims)).all(1)
                    c = c[good]
                    touched[c[:, 0], c[:, 1], c[:, 2]] = True
        cells = torch.nonzero(touched)
        slots = self._allocate(cells)
        # Camera-space voxel centres of every touched block: block corner (float64) + local offsets.
        corner = ((cells + torch.as_tensor(self.block_lo, device=dev)) * self.res).double() * self.voxel
        corner_c = ((corner - t) @ R).float()  # (B, 3)
        local_c = (((self._local.double() + 0.5) * self.voxel) @ R).float()  # (n3, 3)
        xc = corner_c[:, None, :] + local_c[None]  # (B, n3, 3)
        zc = xc[..., 2]
        zs = torch.where(zc > 0, zc, torch.ones_like(zc))
        uf = fx * xc[..., 0] / zs + (cx + 0.5)
        vf = fy * xc[..., 1] / zs + (cy + 0.5)
        inside = (zc > 0) & (uf >= 1e-4) & (uf < w - 1e-4) & (vf >= 1e-4) & (vf < h - 1e-4)
        ui = uf.clamp(0, w - 1).long()
        vi = vf.clamp(0, h - 1).long()
        dd = d[vi, ui]
        mult = torch.sqrt(((ui - cx) / fx) ** 2 + ((vi - cy) / fy) ** 2 + 1.0).float()
        sdf = (dd - zc) * mult
        upd = inside & (dd > 0) & (sdf > -self.trunc)
        tsdf_new = torch.clamp(sdf / self.trunc, max=1.0)
        wt, ts = self.weight[slots], self.tsdf[slots]
        ts = torch.where(upd, (ts * wt + tsdf_new) / (wt + 1.0), ts)
        wt = torch.where(upd, wt + 1.0, wt)
        self.tsdf[slots], self.weight[slots] = ts, wt

    def extract_mesh(self, chunk_blocks: int = 8) -> trimesh.Trimesh:
        """Marching cubes at level 0 over observed cubes, in world coordinates, faces towards free space."""
        if self.num_blocks == 0:
            return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
        r, C = self.res, int(chunk_blocks)
        ids = self.block_ids.cpu().numpy()
        tsdf = self.tsdf.cpu().numpy().reshape(-1, r, r, r)
        weight = self.weight.cpu().numpy().reshape(-1, r, r, r)
        chunk_of = ids // C
        verts_all, faces_all, nverts = [], [], 0
        for key in np.unique(chunk_of, axis=0):
            c0 = key * C  # first grid cell of this chunk
            # The chunk's cubes have their max corner at local voxels 1..C*r; voxel 0 is the
            # last voxel layer of the neighbouring chunk, so chunks tile the cubes exactly once.
            n = C * r + 1
            vol = np.ones((n, n, n), dtype=np.float32)
            wgt = np.zeros((n, n, n), dtype=np.float32)
            near = np.all((ids >= c0 - 1) & (ids < c0 + C), axis=1)
            for b in np.nonzero(near)[0]:
                off = (ids[b] - c0) * r + 1  # local voxel index of the block's first voxel
                lo = np.maximum(off, 0)
                hi = np.minimum(off + r, n)
                if np.any(hi <= lo):
                    continue
                src = tuple(slice(l - o, h - o) for l, h, o in zip(lo, hi, off))
                dst = tuple(slice(l, h) for l, h in zip(lo, hi))
                vol[dst] = tsdf[b][src]
                wgt[dst] = weight[b][src]
            obs = wgt > 0
            cube = np.zeros_like(obs)
            cube[1:, 1:, 1:] = (obs[1:, 1:, 1:] & obs[:-1, 1:, 1:] & obs[1:, :-1, 1:] & obs[1:, 1:, :-1]
                                & obs[:-1, :-1, 1:] & obs[:-1, 1:, :-1] & obs[1:, :-1, :-1] & obs[:-1, :-1, :-1])
            if not cube.any():
                continue
            vals = vol[obs]
            if vals.min() >= 0 or vals.max() < 0:
                continue
            try:
                v, f, _, _ = marching_cubes(vol, 0.0, mask=cube)
            except (RuntimeError, ValueError):
                continue
            start_voxel = (c0 + self.block_lo) * r - 1  # world voxel index of local voxel 0
            verts_all.append((v + start_voxel + 0.5) * self.voxel)
            faces_all.append(f + nverts)
            nverts += len(v)
        if not verts_all:
            return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), process=False)
        mesh = trimesh.Trimesh(np.concatenate(verts_all), np.concatenate(faces_all), process=False)
        mesh.merge_vertices(digits_vertex=7)  # vertices on chunk faces appear in both chunks
        return mesh
