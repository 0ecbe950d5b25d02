"""StageSwitch: moves NCSDFSystem from stage 1 (NeuS) to stage 2 (with normal compensation)."""

from __future__ import annotations

import logging

import lightning as L

log = logging.getLogger(__name__)


class StageSwitch(L.Callback):
    """Switches at `stage2_start` global steps. The stage lives in the module's state (a buffer), so a
    run resumed from a stage-1 checkpoint switches at the right step and one resumed in stage 2 stays."""

    def __init__(self, stage2_start: int) -> None:
        self.stage2_start = stage2_start

    def _sync(self, trainer: L.Trainer, pl_module) -> None:
        want = 2 if trainer.global_step >= self.stage2_start else 1
        if pl_module.current_stage < want:
            pl_module.set_stage(2)
            log.info("stage 2 (normal compensation) from step %d", trainer.global_step)
            for logger in trainer.loggers:
                logger.log_metrics({"train/stage_switch_step": float(trainer.global_step)}, step=trainer.global_step)
        elif pl_module.current_stage >= 2:
            pl_module.set_stage(pl_module.current_stage)  # keep f_n trainable after a resume

    def on_train_start(self, trainer, pl_module) -> None:
        self._sync(trainer, pl_module)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        self._sync(trainer, pl_module)
