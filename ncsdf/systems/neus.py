"""NeuSSystem: volume rendering of an SDF trained with colour, prior-normal and eikonal losses.

With lambda_n = 0 it is plain NeuS (or VolSDF with `density=volsdf`); with the default
lambda_n = lambda_e = 0.1 it is the "MLP(baseline)" / prior-guided NeuS of the paper's ablation table.
The optional terms of the baselines (`conf/method/`): MonoSDF's depth loss (lambda_d) and smoothness
(lambda_smooth), NeuRIS's filtered normal prior (`prior_filter`).
"""

from __future__ import annotations

import math
from pathlib import Path

from typing import TYPE_CHECKING

import lightning as L
import torch
from torch import nn

from ncsdf.compute import EXACT, ComputePolicy
from ncsdf.render.rays import near_far_from_box, world_to_camera
from ncsdf.run_dir import VALIDATION
from ncsdf.render.volume import SamplingConfig, render_rays
from ncsdf.systems.losses import (
    COLOR_REDUCTIONS,
    NORMAL_ERRORS,
    angle_deg,
    color_loss,
    depth_loss,
    eikonal_loss,
    smoothness_loss,
)
from ncsdf.utils.images import depth_to_rgb, log_images, normal_to_rgb, save_png, to_uint8


if TYPE_CHECKING:
    from ncsdf.render.sdf_cache import UpsamplingSDFCache
    from ncsdf.systems.prior_filter import NormalPriorFilter


class NonFiniteLossError(RuntimeError):
    """Training produced non-finite losses too many times in a row."""


class IncompatibleConfigError(ValueError):
    """The system's settings need something the rest of the config does not provide."""


def warmup_cosine(step: int, warmup_steps: int, max_steps: int, final_ratio: float) -> float:
    """Learning-rate factor: linear warm-up, then cosine decay to `final_ratio` (NeuS schedule)."""
    if warmup_steps > 0 and step < warmup_steps:
        return (step + 1) / warmup_steps
    progress = min(max(step - warmup_steps, 0) / max(max_steps - warmup_steps, 1), 1.0)
    return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


class NeuSSystem(L.LightningModule):
    """Geometry + colour + density, volume-rendered, optimised with paper eq. 12 (plus the baselines' terms)."""

    def __init__(
        self,
        geometry: nn.Module,
        color: nn.Module,
        density: nn.Module,
        n_samples: int = 64,
        n_importance: int = 64,
        up_sample_steps: int = 4,
        up_sample_probes: int = 0,
        upsampling_cache: UpsamplingSDFCache | None = None,
        lambda_n: float = 0.1,
        lambda_e: float = 0.1,
        color_reduction: str = "mean",
        normal_error: str = "l1_cos",
        lambda_d: float = 0.0,
        depth_min_rays: int = 8,
        lambda_smooth: float = 0.0,
        smooth_offset: float = 0.01,
        prior_filter: NormalPriorFilter | None = None,
        lr: float = 1e-3,
        warmup_steps: int = 500,
        lr_final_ratio: float = 0.05,
        cos_anneal_steps: int = 0,
        min_near: float = 0.0,
        val_chunk: int = 4096,
        max_nonfinite: int = 20,
        compute: ComputePolicy = EXACT,
    ) -> None:
        super().__init__()
        if color_reduction not in COLOR_REDUCTIONS:
            raise ValueError(f"system.color_reduction must be one of {COLOR_REDUCTIONS}, got {color_reduction!r}")
        if normal_error not in NORMAL_ERRORS:
            raise ValueError(f"system.normal_error must be one of {tuple(NORMAL_ERRORS)}, got {normal_error!r}")
        self.save_hyperparameters(ignore=["geometry", "color", "density", "compensation", "prior_filter",
                                          "upsampling_cache", "compute"])
        self.geometry = geometry
        self.color = color
        self.density = density
        self.prior_filter = prior_filter
        self.upsampling_cache = upsampling_cache  # None: the up-sampling reads the network (NeuS)
        self._prior_kept: torch.Tensor | None = None  # fraction of rays whose prior the filter kept (logged)
        if up_sample_probes < 0:
            raise ValueError(f"system.up_sample_probes must be >= 0 (0: the coarse samples), got {up_sample_probes}")
        self.sampling = SamplingConfig(n_samples=n_samples, n_importance=n_importance, up_sample_steps=up_sample_steps,
                                       up_sample_probes=up_sample_probes)
        self._nonfinite_in_row = 0
        self.compute = compute  # how the numbers are computed (ncsdf/compute.py)
        compute.apply(self)

    # ---- rendering -------------------------------------------------------------------------
    def cos_anneal_ratio(self) -> float:
        steps = self.hparams.cos_anneal_steps
        return 1.0 if steps <= 0 else min(1.0, self.global_step / steps)

    def render(self, rays_o: torch.Tensor, rays_d: torch.Tensor, training: bool) -> dict[str, torch.Tensor]:
        """Volume-render rays; the up-sampling reads `upsampling_cache` when there is one (in training and
        validation alike: validation probes it at `up_sample_probes` depths too, at no network cost)."""
        near, far = near_far_from_box(rays_o, rays_d, min_near=self.hparams.min_near)
        cached = self.upsampling_cache is not None
        if cached and not self.upsampling_cache.filled:  # rendered outside a fit (a notebook, a loaded run)
            self.upsampling_cache.update(self.global_step, self.geometry.sdf)
        return render_rays(
            self.geometry,
            self.color,
            self.density,
            rays_o,
            rays_d,
            near,
            far,
            self.sampling,
            perturb=training,
            create_graph=training,
            cos_anneal_ratio=self.cos_anneal_ratio() if training else 1.0,
            upsample_sdf=self.upsampling_cache if cached else None,
        )

    @staticmethod
    def z_depth(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Rendered depth along the camera's optical axis (R,), normalised by the opacity (MonoSDF)."""
        along_ray = out["depth"][..., 0] / (out["opacity"][..., 0] + 1e-8)
        return along_ray * (batch["rays_d"] * batch["rotation"][..., 2]).sum(-1)

    def supervised_normal(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The rendered normal compared with the prior (stage 1: the SDF normal), in world frame."""
        return out["normal"]

    def normal_error(self, pred_cam: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
        """Per-ray error between a rendered normal and the prior (camera frame): `system.normal_error`,
        l1_cos = L1 + (1 - cos) (paper eq. 14, MonoSDF) or angle (NeuRIS)."""
        return NORMAL_ERRORS[self.hparams.normal_error](pred_cam, prior)

    def normal_term(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """L_n between the supervised rendered normal (in the camera frame) and the prior; with a
        `prior_filter` (NeuRIS), the mean over the rays whose prior it keeps (the rest: colour only)."""
        pred_cam = world_to_camera(self.supervised_normal(out, batch), batch["rotation"])
        per_ray = self.normal_error(pred_cam, batch["normal"])
        if self.prior_filter is None:
            return per_ray.mean()
        keep = self.prior_filter.keep(batch["views"], batch["image"], batch["uv"][:, 0], batch["uv"][:, 1],
                                      self.z_depth(out, batch).detach(), batch["normal"]).to(per_ray.dtype)
        self._prior_kept = keep.mean().detach()
        return (per_ray * keep).sum() / keep.sum().clamp_min(1.0)

    def depth_term(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """MonoSDF's depth loss on the rays that cross the surface (their SDF samples change sign)."""
        if "depth" not in batch:
            raise IncompatibleConfigError(
                "system.lambda_d > 0 needs monocular depth priors in the batch: use depth=on "
                "(which also makes the dataset load and check its depth files)")
        sdf = out["sdf"]
        crosses = (sdf > 0).any(-1) & (sdf < 0).any(-1)
        return depth_loss(self.z_depth(out, batch), batch["depth"], batch["image"], crosses, self.hparams.depth_min_rays)

    def smoothness_term(self, out: dict[str, torch.Tensor]) -> torch.Tensor:
        """MonoSDF's smoothness: normals at random points of the box and at each ray's most visible sample,
        against normals at points offset by U(-offset/2, offset/2)^3 (MonoSDF: 0.01)."""
        weights = out["weights"].detach()
        best = weights.argmax(-1)
        surface = out["points"].detach()[torch.arange(weights.shape[0], device=weights.device), best]
        uniform = torch.rand_like(surface) * 2.0 - 1.0   # the [-1, 1]^3 box the rays are clipped to
        points = torch.cat([uniform, surface], dim=0)
        neighbours = points + (torch.rand_like(points) - 0.5) * self.hparams.smooth_offset
        _, _, gradients = self.geometry.sdf_and_gradient(torch.cat([points, neighbours], dim=0), create_graph=True)
        g1, g2 = gradients.chunk(2, dim=0)
        return smoothness_loss(g1, g2)

    # ---- training --------------------------------------------------------------------------
    @property
    def total_steps(self) -> int:
        """The run length, read from the trainer (`schedule.max_steps`)."""
        return int(self.trainer.max_steps)

    def prepare_step(self, step: int, total_steps: int) -> None:
        """What changes from step to step before one trains: the geometry's, density's and prior filter's
        schedules, and the up-sampling cache's refresh (benchmarks call it as training does)."""
        self.geometry.set_progress(step, total_steps)
        self.density.set_progress(step, total_steps)
        if self.prior_filter is not None:
            self.prior_filter.set_progress(step, total_steps)
        if self.upsampling_cache is not None:
            self.upsampling_cache.update(step, self.geometry.sdf)

    def on_train_batch_start(self, batch, batch_idx: int) -> None:
        self.prepare_step(self.global_step, self.total_steps)

    def compute_losses(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        hp = self.hparams
        losses = {"color": color_loss(out["rgb"], batch["rgb"], hp.color_reduction), "eikonal": eikonal_loss(out["gradients"])}
        total = losses["color"] + hp.lambda_e * losses["eikonal"]
        for name, weight, term in (("normal", hp.lambda_n, lambda: self.normal_term(out, batch)),
                                   ("depth", hp.lambda_d, lambda: self.depth_term(out, batch)),
                                   ("smooth", hp.lambda_smooth, lambda: self.smoothness_term(out))):
            if weight > 0:
                losses[name] = term()
                total = total + weight * losses[name]
        losses["total"] = total
        return losses

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["nonfinite_in_row"] = self._nonfinite_in_row  # a resumed run counts on towards max_nonfinite

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        self._nonfinite_in_row = int(checkpoint.get("nonfinite_in_row", 0))

    def training_step(self, batch: dict[str, torch.Tensor], batch_idx: int):
        out = self.render(batch["rays_o"], batch["rays_d"], training=True)
        losses = self.compute_losses(out, batch)
        if not torch.isfinite(losses["total"]):
            self._nonfinite_in_row += 1
            if self._nonfinite_in_row >= self.hparams.max_nonfinite:
                raise NonFiniteLossError(
                    f"training stopped at step {self.global_step}: the loss was non-finite "
                    f"{self._nonfinite_in_row} steps in a row ({ {k: float(v.detach()) for k, v in losses.items()} }); "
                    "lower the learning rate or check the input data"
                )
            return None  # skip this step's update
        self._nonfinite_in_row = 0
        bs = batch["rays_o"].shape[0]
        self.log_dict({f"train/loss_{k}": v for k, v in losses.items()}, batch_size=bs)
        self.log_dict({f"train/{k}": v for k, v in self.density.log_values().items()}, batch_size=bs)
        if self._prior_kept is not None:
            self.log("train/prior_kept_fraction", self._prior_kept, batch_size=bs)
        self.log("train/psnr", -10.0 * torch.log10(((out["rgb"] - batch["rgb"]) ** 2).mean().detach()), prog_bar=True, batch_size=bs)
        # pixel-sampler schedules (e.g. IPS r and l_i), drawn with the batch
        self.log_dict({f"train/{k}": v for k, v in batch.get("sampler_log", {}).items()}, batch_size=bs)
        return losses["total"]

    # ---- validation ------------------------------------------------------------------------
    def render_image(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Chunked whole-image rendering; returns per-pixel maps (H*W, C) in camera frame."""
        chunk = self.hparams.val_chunk
        parts: dict[str, list[torch.Tensor]] = {}
        for start in range(0, batch["rays_o"].shape[0], chunk):
            sl = slice(start, start + chunk)
            out = self.render(batch["rays_o"][sl], batch["rays_d"][sl], training=False)
            maps = self.image_maps(out, {k: v[sl] for k, v in batch.items() if torch.is_tensor(v) and v.ndim > 0})
            for k, v in maps.items():
                parts.setdefault(k, []).append(v.detach())
        return {k: torch.cat(v, dim=0) for k, v in parts.items()}

    def image_maps(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Per-pixel maps shown in validation: rgb, camera-frame SDF normal, depth."""
        normal = torch.nn.functional.normalize(world_to_camera(out["normal"], batch["rotation"]), dim=-1)
        return {"rgb": out["rgb"], "normal_sdf": normal, "depth": out["depth"][..., 0]}

    def validation_step(self, batch: dict[str, torch.Tensor], batch_idx: int) -> None:
        h, w = int(batch["height"]), int(batch["width"])
        maps = self.render_image(batch)
        mse = ((maps["rgb"] - batch["rgb"]) ** 2).mean()
        self.log("val/psnr", -10.0 * torch.log10(mse), batch_size=1)
        self.log("val/normal_prior_angle_deg", angle_deg(maps["normal_sdf"], batch["normal"]).mean(), batch_size=1)
        if self.trainer.is_global_zero:
            self.save_validation_images(maps, batch, h, w, batch_idx)

    def validation_pictures(self, maps: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], h: int, w: int) -> dict[str, torch.Tensor]:
        return {
            "rgb": torch.cat([maps["rgb"].reshape(h, w, 3), batch["rgb"].reshape(h, w, 3)], dim=1),
            "normal_sdf": torch.cat([normal_to_rgb(maps["normal_sdf"].reshape(h, w, 3)), normal_to_rgb(batch["normal"].reshape(h, w, 3))], dim=1),
            "depth": depth_to_rgb(maps["depth"].reshape(h, w)),
        }

    def save_validation_images(self, maps, batch, h: int, w: int, view: int) -> None:
        pictures = self.validation_pictures(maps, batch, h, w)
        out_dir = Path(self.trainer.default_root_dir) / VALIDATION
        as_uint8 = {}
        for name, img in pictures.items():
            save_png(out_dir / f"step{self.global_step:06d}_view{view:02d}_{name}.png", img)
            as_uint8[f"view{view:02d}/{name}"] = to_uint8(img)
        log_images(self.loggers, as_uint8, self.global_step)

    # ---- optimisation ----------------------------------------------------------------------
    def parameter_groups(self) -> list[dict]:
        """Optimizer groups; geometry models may define their own (e.g. grids at a higher lr)."""
        lr = self.hparams.lr
        groups = list(self.geometry.parameter_groups(lr))
        groups.append({"params": list(self.color.parameters()), "lr": lr, "name": "color"})
        groups.append({"params": list(self.density.parameters()), "lr": lr, "name": "density"})
        return groups

    def optimizer(self) -> torch.optim.Adam:
        """Adam over `parameter_groups` (fused or the per-parameter loop, as the compute policy says)."""
        return self.compute.adam(self.parameter_groups(), lr=self.hparams.lr)

    def backward(self, loss: torch.Tensor, *args, **kwargs) -> None:
        """Backpropagate `loss` into the trainable parameters, passed as the backward's inputs, so autograd prunes
        the paths that lead only to the sample points (a leaf of the SDF gradient's graph: the trilinear weights'
        and encodings' derivatives w.r.t. x); the parameter gradients are bit-identical to a plain
        `loss.backward()` (tests/test_backward.py)."""
        loss.backward(*args, inputs=[p for p in self.parameters() if p.requires_grad], **kwargs)

    def configure_optimizers(self):
        optimizer = self.optimizer()
        hp, total = self.hparams, self.total_steps
        scheduler = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: warmup_cosine(step, hp.warmup_steps, total, hp.lr_final_ratio)
        )
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": scheduler, "interval": "step"}}
