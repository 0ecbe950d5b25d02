"""Per-pixel filters that decide where the monocular normal prior is used (NeuRIS's adaptive prior).

NeuRIS (Wang et al., "NeuRIS: Neural Reconstruction of Indoor Scenes Using Normal Priors", ECCV 2022)
uses the prior normal of a pixel only where the geometry is consistent with the images: a patch
around the pixel is warped into neighbouring views through the plane of the rendered point and a
normal, and compared by normalised cross-correlation (NCC); elsewhere the pixel is trained on colour
only. `NeurisPriorFilter` does that check with the plane of the rendered depth and the PRIOR normal
(is the prior consistent with the images?). Values taken from NeuRIS's code
(github.com/jiepengwang/NeuRIS):

- Patch: `models/dataset.py` `score_pixels_ncc` calls `prepare_patches_src` (`models/patch_match_cuda.py`)
  with `window_size, window_step = 11, 2` at full resolution, which samples offsets -6, -4, ..., 6:
  7 x 7 samples, 2 px apart (`patch_size=7`, `patch_step=2`).
- Score and threshold: `compute_NCC_score` returns 1 - NCC ("smaller, better");
  `confs/neuris.conf` `patchmatch_thres_ncc_robust = 0.66`, used as `score < 0.66`
  (`exp_runner.py` `patch_match`), i.e. NCC > 0.34 (`ncc_threshold=0.34`).
- Regularised NCC: `compute_NCC_score` clamps the patch covariance to >= 10, adds 20 and divides by
  sqrt(var_ref * var_src) + 1e-3 (grey levels 0..255, sums over the patch), clipped to [-1, 1]; a patch
  with zero variance gets NCC 1. Low-texture patches therefore pass (`cov_floor`, `cov_offset`; its upper
  clamp of the covariance at 1e6 is left out, it cannot bind for 7 x 7 patches of 0..255 values).
- Neighbours: `score_pixels_ncc` without `neighbors.txt` uses images idx-3..idx+3 by index (6 views);
  one-sided idx+1..idx+3 / idx-3..idx-1 at the ends (`num_neighbours=6`). Here: the `num_neighbours`
  nearest images by index (ties to the lower index), so an end image keeps 6 (image 0: 1..6).
  Camera-centre distance is not used (NeuRIS uses it only through openMVS's `neighbors.txt`).
- Aggregation: a neighbour whose score is >= 0.66 is treated as occluded and dropped
  (`check_occlusion = True`); the score is the mean over the remaining ones and a pixel needs at least
  `min_neighbors_ncc = 3` of them, otherwise its score is 1.0 (prior not used). As the mean of passing
  scores always passes, this is "at least 3 neighbours with NCC > threshold" (`min_agreeing=3`).
- A neighbour counts only if the whole patch lies inside both images (`compute_NCC_score`'s
  `mask_patches_valid`); a pixel with no such neighbour gets score 1.0, i.e. no prior
  (`keep_without_evidence=False`).
- Schedule: `exp_runner.py` runs the check when `iter_step > patchmatch_start` with
  `patchmatch_start = 6e4` of `end_iter = 160000` (`confs/neuris.conf`), i.e. 0.375 of the run; before
  that `patchmatch_out` is None and `models/loss.py` applies the normal loss on every pixel.
- Grey image: OpenCV's BGR2GRAY weights (0.299 R + 0.587 G + 0.114 B) on 0..255 values.

Not mirrored (need state or inputs this interface does not have): NeuRIS also drops a pixel whose
rendered normal is > 30 degrees from the prior, whose last stored score (`confidence_accum`, which
keeps a failed pixel failed) is >= 0.66, it scores the rendered (peak) normal rather than the prior,
and it denoises the images (`cv.fastNlMeansDenoisingColored`) before the grey conversion.
"""

from __future__ import annotations

import weakref

import torch
import torch.nn.functional as F

# OpenCV's RGB -> grey weights (NeuRIS converts with cv.cvtColor(..., COLOR_BGR2GRAY) on BGR images).
_GREY_WEIGHTS = (0.299, 0.587, 0.114)


class NormalPriorFilter:
    """Base: keeps the prior on every pixel (no filtering)."""

    def set_progress(self, step: int, total_steps: int) -> None:
        """Tell the filter where training is; the base filter has no schedule."""

    def keep(self, views, image: torch.Tensor, u: torch.Tensor, v: torch.Tensor,
             z_depth: torch.Tensor, normal_cam: torch.Tensor) -> torch.Tensor:
        """(R,) bool: True where the normal prior of the ray is used; here always True."""
        return torch.ones(image.shape[0], dtype=torch.bool, device=image.device)


def _normalise_coord(c: torch.Tensor, size: int) -> torch.Tensor:
    """Pixel-centre coordinate (0..size-1) -> grid_sample's [-1, 1] with align_corners=True."""
    if size <= 1:
        return torch.zeros_like(c)
    return c * (2.0 / (size - 1)) - 1.0


class NeurisPriorFilter(NormalPriorFilter):
    """NeuRIS's photometric check of the prior normal: keep the prior where the patch, warped through
    the plane (rendered depth, prior normal) into neighbouring views, matches them by NCC.

    Low-texture patches pass (NeuRIS's regularised NCC tends to 1 as the variance goes to 0): the
    images cannot refute the prior there, and that is where the prior helps most. A neighbour where
    the patch leaves its image, or the plane is behind either camera, gives no evidence; a pixel with
    fewer than `min_agreeing` agreeing neighbours loses its prior (NeuRIS), also when no neighbour sees
    it, unless `keep_without_evidence` (then pixels that no neighbour sees keep the prior).
    `min_agreeing` is capped at the number of neighbour images that exist.

    patch_size: samples per patch side; patch_step: pixels between samples; ncc_threshold: a neighbour
    agrees when its NCC exceeds it (NeuRIS's 0.66 is on 1 - NCC); num_neighbours: images compared;
    min_agreeing: agreeing neighbours needed; start_fraction: share of the run before the check starts;
    cov_floor, cov_offset: NeuRIS's NCC regularisation (grey levels^2, patch sums).
    """

    def __init__(
        self,
        patch_size: int = 7,
        ncc_threshold: float = 0.34,
        num_neighbours: int = 6,
        start_fraction: float = 0.375,
        patch_step: float = 2.0,
        min_agreeing: int = 3,
        cov_floor: float = 10.0,
        cov_offset: float = 20.0,
        keep_without_evidence: bool = False,
    ) -> None:
        if patch_size < 2:
            raise ValueError(f"patch_size must be >= 2 samples per side, got {patch_size}")
        if num_neighbours < 1 or min_agreeing < 1:
            raise ValueError(f"num_neighbours and min_agreeing must be >= 1, got {num_neighbours}, {min_agreeing}")
        if patch_step <= 0:
            raise ValueError(f"patch_step must be > 0, got {patch_step}")
        self.patch_size = int(patch_size)
        self.patch_step = float(patch_step)
        self.ncc_threshold = float(ncc_threshold)
        self.num_neighbours = int(num_neighbours)
        self.min_agreeing = int(min_agreeing)
        self.start_fraction = float(start_fraction)
        self.cov_floor = float(cov_floor)
        self.cov_offset = float(cov_offset)
        self.keep_without_evidence = bool(keep_without_evidence)
        self._step, self._total = 0, 1
        self._rgb_ref = None  # weak reference to the views.rgb the cache was built from
        self._grey: torch.Tensor | None = None  # (1, 1, N, H, W) grey levels 0..255
        self._neighbours: torch.Tensor | None = None  # (N, k) long

    # -- schedule ---------------------------------------------------------------------------------
    def set_progress(self, step: int, total_steps: int) -> None:
        """Record the step; the check runs only once step > start_fraction * total_steps, as NeuRIS
        runs its patch match only after `patchmatch_start` (the prior is used everywhere before)."""
        self._step, self._total = int(step), max(int(total_steps), 1)

    @property
    def active(self) -> bool:
        """Whether `keep` filters at the current step (inactive until `set_progress` says otherwise)."""
        if self.start_fraction <= 0.0:
            return True
        return self._step > self.start_fraction * self._total

    # -- caches -----------------------------------------------------------------------------------
    def _prepare(self, views) -> None:
        """Grey images and the neighbour table, computed once per `views.rgb` tensor."""
        rgb = views.rgb
        if self._rgb_ref is not None and self._rgb_ref() is rgb and self._grey is not None:
            return
        n, h, w = int(views.num_images), int(views.height), int(views.width)
        weights = torch.tensor(_GREY_WEIGHTS, dtype=torch.float32, device=rgb.device)
        grey = (rgb.float() @ weights) * 255.0
        self._grey = grey.reshape(1, 1, n, h, w).contiguous()
        # The num_neighbours nearest images by index (NeuRIS: adjacent views), ties to the lower index.
        idx = torch.arange(n, device=rgb.device)
        key = (idx[:, None] - idx[None, :]).abs() * n + idx[None, :]  # index distance, then lower index
        key.fill_diagonal_(n * n + n)
        k = min(self.num_neighbours, n - 1)
        self._neighbours = key.argsort(dim=1)[:, :k]
        self._rgb_ref = weakref.ref(rgb)

    def neighbour_table(self, views) -> torch.Tensor:
        """(N, k) long: the images each image is compared with, nearest index first (k <= num_neighbours)."""
        self._prepare(views)
        return self._neighbours

    def _sample(self, image: torch.Tensor, x: torch.Tensor, y: torch.Tensor, n: int, h: int, w: int) -> torch.Tensor:
        """Bilinear grey values at pixel coordinates (x, y) (R, P) of per-ray images (R,)."""
        z = image.to(x.dtype)[:, None].expand_as(x)
        grid = torch.stack([_normalise_coord(x, w), _normalise_coord(y, h), _normalise_coord(z, n)], dim=-1)
        # A 3-D grid over (image, row, column): exact integer image coordinates make the trilinear
        # sample a bilinear one inside that image, so one call serves rays of different images.
        out = F.grid_sample(self._grey, grid[None, None], mode="bilinear", padding_mode="border", align_corners=True)
        return out[0, 0, 0]

    def _offsets(self, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
        """Patch sample offsets in pixels, (P,) each for columns and rows."""
        r = (torch.arange(self.patch_size, device=device, dtype=torch.float32) - (self.patch_size - 1) / 2) * self.patch_step
        dy, dx = torch.meshgrid(r, r, indexing="ij")
        return dx.reshape(-1), dy.reshape(-1)

    def _ncc(self, ref: torch.Tensor, src: torch.Tensor) -> torch.Tensor:
        """NeuRIS's regularised NCC of patches (R, P) of grey levels 0..255: (R,) in [-1, 1]."""
        ref_c = ref - ref.mean(dim=-1, keepdim=True)
        src_c = src - src.mean(dim=-1, keepdim=True)
        cov = (ref_c * src_c).sum(-1)
        denom = torch.sqrt((ref_c.square().sum(-1) * src_c.square().sum(-1)).clamp_min(0.0))
        ncc = (cov.clamp_min(self.cov_floor) + self.cov_offset) / (denom + 1e-3)
        ncc = torch.where(denom == 0, torch.ones_like(ncc), ncc)
        return ncc.clamp(-1.0, 1.0)

    # -- the check --------------------------------------------------------------------------------
    @torch.no_grad()
    def keep(self, views, image: torch.Tensor, u: torch.Tensor, v: torch.Tensor,
             z_depth: torch.Tensor, normal_cam: torch.Tensor) -> torch.Tensor:
        """(R,) bool: True where the prior normal is used for the ray (all True before the start)."""
        num_rays = image.shape[0]
        if not self.active:
            return torch.ones(num_rays, dtype=torch.bool, device=image.device)
        self._prepare(views)
        n, h, w = int(views.num_images), int(views.height), int(views.width)
        device = self._grey.device
        image = image.to(device).long().reshape(-1)
        u = u.to(device, torch.float32).reshape(-1)
        v = v.to(device, torch.float32).reshape(-1)
        z = z_depth.to(device, torch.float32).reshape(-1)
        normal = normal_cam.to(device, torch.float32).reshape(-1, 3)
        K, c2w = views.K.to(device, torch.float32), views.c2w.to(device, torch.float32)
        w2c = torch.linalg.inv(c2w)

        # Reference patch: pixel coordinates (R, P), and it must lie inside the reference image.
        dx, dy = self._offsets(device)
        x_ref, y_ref = u[:, None] + dx, v[:, None] + dy
        inside_ref = ((x_ref >= 0) & (x_ref <= w - 1) & (y_ref >= 0) & (y_ref <= h - 1)).all(-1)
        patch_ref = self._sample(image, x_ref, y_ref, n, h, w)

        # Plane n . X = c in the reference camera frame through X0 = z * (x, y, 1) (camera_rays' convention).
        Kr = K[image]
        fx, fy, cx, cy = Kr[:, 0, 0], Kr[:, 1, 1], Kr[:, 0, 2], Kr[:, 1, 2]
        q = torch.stack([(x_ref - cx[:, None]) / fx[:, None], (y_ref - cy[:, None]) / fy[:, None], torch.ones_like(x_ref)], -1)
        q0 = torch.stack([(u - cx) / fx, (v - cy) / fy, torch.ones_like(u)], -1)
        c = (normal * q0).sum(-1) * z
        plane_ok = torch.isfinite(c) & (c.abs() > 1e-8) & (z > 0) & torch.isfinite(normal).all(-1)
        c_safe = torch.where(plane_ok, c, torch.ones_like(c))
        # Depth along each patch sample's ray to the plane: > 0 means the plane is in front of the camera.
        lam = c_safe[:, None] / (q * normal[:, None, :]).sum(-1)
        front_ref = (torch.isfinite(lam) & (lam > 0)).all(-1)
        base_ok = inside_ref & plane_ok & front_ref

        agree = torch.zeros(num_rays, dtype=torch.int32, device=device)
        seen = torch.zeros(num_rays, dtype=torch.bool, device=device)
        p_ref = torch.stack([x_ref, y_ref, torch.ones_like(x_ref)], -1)  # (R, P, 3) homogeneous pixels
        Kr_inv = torch.zeros(num_rays, 3, 3, device=device)
        Kr_inv[:, 0, 0], Kr_inv[:, 0, 2] = 1.0 / fx, -cx / fx
        Kr_inv[:, 1, 1], Kr_inv[:, 1, 2] = 1.0 / fy, -cy / fy
        Kr_inv[:, 2, 2] = 1.0
        table = self._neighbours[image]  # (R, k)
        for slot in range(table.shape[1]):
            src = table[:, slot]
            # Reference camera -> source camera, then the plane-induced homography
            # H = K_s (R + t n^T / c) K_r^-1 (skew-free K, as pixel_directions_camera).
            rel = w2c[src] @ c2w[image]
            M = rel[:, :3, :3] + rel[:, :3, 3:] @ (normal / c_safe[:, None])[:, None, :]
            Ks = K[src]
            Ks_clean = torch.zeros_like(Ks)
            Ks_clean[:, 0, 0], Ks_clean[:, 0, 2] = Ks[:, 0, 0], Ks[:, 0, 2]
            Ks_clean[:, 1, 1], Ks_clean[:, 1, 2] = Ks[:, 1, 1], Ks[:, 1, 2]
            Ks_clean[:, 2, 2] = 1.0
            H = Ks_clean @ M @ Kr_inv
            warped = p_ref @ H.transpose(-1, -2)  # (R, P, 3)
            wz = warped[..., 2]
            # With lam > 0, wz > 0 means the plane point is in front of the source camera; behind it,
            # the division would mirror the point into the image.
            front_src = (wz > 1e-8).all(-1)
            x_src, y_src = warped[..., 0] / wz, warped[..., 1] / wz
            inside_src = ((x_src >= 0) & (x_src <= w - 1) & (y_src >= 0) & (y_src <= h - 1)).all(-1)
            valid = base_ok & front_src & inside_src
            x_src = torch.where(valid[:, None], x_src, torch.zeros_like(x_src))  # no inf/nan into grid_sample
            y_src = torch.where(valid[:, None], y_src, torch.zeros_like(y_src))
            patch_src = self._sample(src, x_src, y_src, n, h, w)
            ncc = self._ncc(patch_ref, patch_src)
            agree += (valid & (ncc > self.ncc_threshold)).int()
            seen |= valid

        needed = min(self.min_agreeing, table.shape[1]) if table.shape[1] > 0 else 1
        keep = agree >= needed
        if self.keep_without_evidence:
            keep |= ~seen
        return keep
