"""NCSDFSystem: NeuSSystem plus view-dependent normal compensation and two-stage training (paper 3.2).

Stage 1 is exactly NeuS training. From step `stage2_start` on (stage 2), f_n is trained jointly and
the normal loss compares the rendered compensated normal N_comp with the prior.
"""

from __future__ import annotations

import logging

import torch
from torch import nn

from ncsdf.render.rays import world_to_camera
from ncsdf.systems.neus import IncompatibleConfigError, NeuSSystem
from ncsdf.utils.images import normal_to_rgb

log = logging.getLogger(__name__)


class NCSDFSystem(NeuSSystem):
    """Adds f_n (own optimizer group, frozen in stage 1) and renders N_comp with the colour weights.

    The system owns its stage: a buffer (so it is checkpointed) that switches to 2 at `stage2_start`.
    A run resumed from a stage-1 checkpoint switches at the right step; one resumed in stage 2 stays.
    """

    def __init__(
        self,
        compensation: nn.Module,
        stage2_start: int = 300,
        compensation_lr: float | None = None,
        compensation_min_weight: float = 1e-4,
        texture_gate: float | None = 0.2,
        **kwargs,
    ) -> None:
        super().__init__(**kwargs)
        if texture_gate is not None and texture_gate <= 0:
            raise ValueError(f"texture_gate must be positive or null, got {texture_gate}")
        self.compensation = self.compute.apply(compensation)
        self.stage2_start = stage2_start
        self.texture_gate = texture_gate
        self.compensation_lr = compensation_lr
        self.compensation_min_weight = compensation_min_weight
        self.register_buffer("stage", torch.tensor(1, dtype=torch.long))
        self._stage = 1  # the buffer's value on the host: read several times a step, without a device sync on a GPU
        self.register_load_state_dict_post_hook(NCSDFSystem._read_stage_buffer)
        self.compensation.requires_grad_(False)

    # ---- stages ----------------------------------------------------------------------------
    @property
    def current_stage(self) -> int:
        return self._stage

    def set_stage(self, stage: int) -> None:
        """Stage 2 unfreezes f_n and supervises N_comp."""
        self.stage.fill_(stage)
        self._stage = int(stage)
        self.compensation.requires_grad_(stage >= 2)

    @staticmethod
    def _read_stage_buffer(module: NCSDFSystem, incompatible_keys) -> None:
        """After a checkpoint is loaded: the host copy of the stage from the loaded buffer."""
        module._stage = int(module.stage)

    def _switch_if_due(self) -> None:
        """Switch to stage 2 once `stage2_start` is reached."""
        if self.current_stage < 2 and self.global_step >= self.stage2_start:
            self.set_stage(2)
            log.info("stage 2 (normal compensation) from step %d", self.global_step)
            for logger in self.loggers:
                logger.log_metrics({"train/stage_switch_step": float(self.global_step)}, step=self.global_step)

    def on_train_start(self) -> None:
        self.set_stage(self.current_stage)  # a resumed run: f_n trainable again if the checkpoint is in stage 2
        self._switch_if_due()

    def on_train_batch_start(self, batch, batch_idx: int) -> None:
        super().on_train_batch_start(batch, batch_idx)
        self._switch_if_due()

    def _no_texture_message(self) -> str:
        return (
            "system.texture_gate needs per-pixel texture maps, which only sampler=ips provides; "
            "use sampler=ips or set system.texture_gate=null"
        )

    # ---- rendering -------------------------------------------------------------------------
    def compensated_normal(self, out: dict[str, torch.Tensor]) -> torch.Tensor:
        """N_comp = sum_i w_i Rz Ry Rx n_i (paper eq. 7 and 9), world frame.

        f_n runs only on samples whose weight exceeds `compensation_min_weight`: the others add at
        most that weight each to N_comp, and skipping them makes stage 2 nearly as cheap as stage 1.
        """
        weights = out["weights"]
        keep = (weights > self.compensation_min_weight).reshape(-1).nonzero()[:, 0]
        flat = lambda key: out[key].reshape(-1, out[key].shape[-1]).index_select(0, keep)
        rotated = self.compensation(flat("points"), flat("dirs"), flat("normals"), flat("features"))
        kept_weights = weights.reshape(-1).index_select(0, keep)[:, None]
        ray = torch.div(keep, weights.shape[-1], rounding_mode="floor")
        n_comp = torch.zeros(weights.shape[0], 3, dtype=rotated.dtype, device=rotated.device)
        return n_comp.index_add(0, ray, kept_weights * rotated)

    def supervised_normal(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        if self.current_stage >= 2:
            return self.compensated_normal(out)
        return out["normal"]

    def normal_term(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """Stage 2: L_n on N_comp (paper eq. 14). With `texture_gate` t (our addition), each ray mixes
        g * L_n(N_comp) + (1 - g) * L_n(N_sdf), g = min(texture / t, 1): compensation only where the
        image has texture, because on texture-less walls colour cannot tell a prior bias from a bent
        surface, and measured runs bent exactly those walls."""
        if self.current_stage < 2 or self.texture_gate is None:
            return super().normal_term(out, batch)
        if "texture" not in batch:
            raise IncompatibleConfigError(self._no_texture_message())
        rotation, prior = batch["rotation"], batch["normal"]
        gate = (batch["texture"] / self.texture_gate).clamp(0.0, 1.0)
        per_ray = (1.0 - gate) * self.normal_error(world_to_camera(out["normal"], rotation), prior)
        # f_n runs only on rays with some texture (g > 0); on most wall pixels g = 0.
        textured = (gate > 0).nonzero()[:, 0]
        if textured.numel() > 0:
            sub = {k: out[k].index_select(0, textured) for k in ("weights", "points", "dirs", "normals", "features")}
            comp = world_to_camera(self.compensated_normal(sub), rotation.index_select(0, textured))
            comp_loss = self.normal_error(comp, prior.index_select(0, textured))
            per_ray = per_ray.index_add(0, textured, gate.index_select(0, textured) * comp_loss)
        return per_ray.mean()

    def training_step(self, batch, batch_idx: int):
        if self.texture_gate is not None and "texture" not in batch:  # fails on the first step
            raise IncompatibleConfigError(self._no_texture_message())
        if self.prior_filter is not None:
            raise IncompatibleConfigError(
                "system.prior_filter (NeuRIS's filtered prior) is NeuRIS's alternative to normal compensation "
                "and is not combined with it: use nc=off with prior_filter=neuris, or prior_filter=none")
        loss = super().training_step(batch, batch_idx)
        self.log("train/stage", float(self.current_stage), batch_size=batch["rays_o"].shape[0])
        return loss

    def image_maps(self, out, batch):
        maps = super().image_maps(out, batch)
        with torch.no_grad():
            comp = world_to_camera(self.compensated_normal(out), batch["rotation"])
        maps["normal_comp"] = torch.nn.functional.normalize(comp, dim=-1)
        return maps

    def validation_pictures(self, maps, batch, h: int, w: int):
        pictures = super().validation_pictures(maps, batch, h, w)
        sdf_n = maps["normal_sdf"].reshape(h, w, 3)
        comp_n = maps["normal_comp"].reshape(h, w, 3)
        pictures["normal_comp"] = normal_to_rgb(comp_n)
        # Normal bias map (paper eq. 11): sum over channels of |N_sdf - N_comp|, shown on [0, 0.5].
        bias = (sdf_n - comp_n).abs().sum(-1)
        pictures["normal_bias"] = (bias / 0.5).clamp(0, 1)[..., None].expand(h, w, 3)
        return pictures

    # ---- optimisation ----------------------------------------------------------------------
    def parameter_groups(self) -> list[dict]:
        groups = super().parameter_groups()
        lr = self.hparams.lr if self.compensation_lr is None else self.compensation_lr
        groups.append({"params": list(self.compensation.parameters()), "lr": lr, "name": "compensation"})
        return groups
